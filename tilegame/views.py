"""Pages of the game: /play/ (the HTML5 game) and /leaderboard/; the profile section.

The play page is a shell: ``static/tilegame/play.js`` (an ES module importing
``static/tilegame/engine.js``) creates or resumes a session through the game API, plays it
locally with the same rules as the server and sends the moves in batches.
"""

from __future__ import annotations

from django.contrib.auth.decorators import login_required
from django.core.paginator import Paginator
from django.shortcuts import render
from django.views.decorators.http import require_GET

from tilegame import selectors


@login_required
@require_GET
def play(request):
    profile = selectors.player_profile(request.user)
    return render(
        request,
        "tilegame/play.html",
        {
            "profile": profile,
            "group": request.GET.get("group", ""),
        },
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
