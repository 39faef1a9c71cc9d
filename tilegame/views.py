"""Pages of the game: /play/ (the HTML5 game) and /leaderboard/; the profile section.

The play page is a shell: ``static/tilegame/play.js`` (an ES module importing
``static/tilegame/engine.js``) plays a session locally with the same rules as the server and
sends the moves in batches. The player's active session (the newest, if any) comes in the
page itself, as the API's session JSON with its atlas preloaded, so a returning player's
board needs no API round trip; without one the page creates a session through the API
(a GET never creates one).
"""

from __future__ import annotations

from django.contrib.auth.decorators import login_required
from django.core.paginator import Paginator
from django.shortcuts import render
from django.views.decorators.http import require_GET

from tilegame import selectors
from tilegame.models import GameSession
from tilegame.serializers import SessionSerializer


@login_required
@require_GET
def play(request):
    profile = selectors.player_profile(request.user)
    group = request.GET.get("group", "")
    session = None
    if not group:  # ?group= asks for a new game in that group: the page creates it
        active = (
            selectors.sessions_of_player(player=request.user, status=GameSession.Status.ACTIVE)
            .order_by("-pk")
            .first()
        )
        if active is not None:
            session = SessionSerializer(selectors.session_payload(active)).data
    return render(
        request,
        "tilegame/play.html",
        {"profile": profile, "group": group, "session": session},
    )


@login_required
@require_GET
def leaderboard(request):
    page = Paginator(selectors.leaderboard(), 50).get_page(request.GET.get("page"))
    rows = [
        {
            "rank": s.rank,
            "name": selectors.display_name(s.player),
            "xp": s.xp,
            "level": s.level,
            "total_score": s.total_score,
            "best_score": s.best_score,
            "games": s.games,
            "me": s.player_id == request.user.pk,
        }
        for s in page.object_list
    ]
    return render(
        request,
        "tilegame/leaderboard.html",
        {"rows": rows, "page": page, "me": selectors.player_profile(request.user)},
    )


def profile_section(user) -> dict:
    """For ``TilegameConfig.profile_section``: level, XP and unlocked boosters."""
    return {
        "title": "Tile game",
        "template": "tilegame/profile_section.html",
        "context": selectors.player_profile(user),
    }
