"""Reads of the game: which groups are playable, a player's sessions, the verified state a
client resyncs from, the leaderboard and the profile section.

A player sees only their own sessions: anyone else's is "not found". Nothing read here
for a player names a label, an image or a robot client: unknown and honeypot tiles are
the same opaque kind of token, and tiles appear in a random order.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from django.db.models import F, Q, QuerySet, Window
from django.db.models.functions import RowNumber

from crowdplatform.labels.models import AttributeGroup
from crowdplatform.labels.selectors import playable_attributes
from crowdplatform.labels.services.matches import (
    LabelSnapshot,
    label_snapshot_annotations,
    label_snapshot_from,
)
from tilegame import conf, engine
from tilegame.atlas import Atlas
from tilegame.models import GameSession, PlayerStats, SessionTile


def group_is_playable(group: AttributeGroup) -> bool:
    """A group is playable with ``TILEGAME_MIN_ATTRIBUTES`` attributes that have ground truth."""
    return len(playable_attributes(group=group)) >= conf.min_attributes()


def playable_groups() -> list[AttributeGroup]:
    """Platform groups a session may be drawn from when the player names none."""
    groups = AttributeGroup.objects.filter(owner__isnull=True).order_by("name", "id")
    return [g for g in groups if group_is_playable(g)]


def sessions_of_player(*, player, status: str | None = None) -> QuerySet[GameSession]:
    qs = GameSession.objects.filter(player=player)
    if status:
        qs = qs.filter(status=status)
    return qs.select_related("attribute_group").order_by("-created_at", "-id")


def session_of_player(*, player, session_id: int) -> GameSession | None:
    """The player's own session, or ``None`` (someone else's is indistinguishable from none)."""
    return sessions_of_player(player=player).filter(pk=session_id).first()


@dataclass
class MovesSnapshot:
    """What a move submission reads before it replays: the session (with its verified
    state), its unknown and honeypot tiles by index, and the labels behind the unknown
    tiles as the label system needs them to record matches."""

    session: GameSession
    tiles: dict[int, SessionTile]
    labels: dict[int, LabelSnapshot]


def session_for_moves(*, player, session_id: int, lock: bool = False) -> MovesSnapshot | None:
    """The player's session for a move submission, read in one query (``None``: not theirs).

    Without ``lock`` nothing is locked (the submission's conditional update checks that
    the session did not move on meanwhile); with ``lock`` the session row is locked
    (``FOR UPDATE``; call it inside a transaction).
    """
    rows = (
        SessionTile.objects.filter(session_id=session_id, session__player=player)
        .exclude(kind=SessionTile.Kind.KNOWN)
        .select_related("session")
        .annotate(**label_snapshot_annotations(SessionTile, "label", player_id=player.pk))
        .order_by("index")
    )
    if lock:
        rows = rows.select_for_update(of=("session",))
    tiles = list(rows)
    if tiles:
        session = tiles[0].session
    else:  # a tile set of known tiles only
        query = GameSession.objects.filter(pk=session_id, player=player)
        session = (query.select_for_update() if lock else query).first()
        if session is None:
            return None
    labels = {
        t.label_id: label_snapshot_from(t, t.label_id)
        for t in tiles
        if t.kind == SessionTile.Kind.UNKNOWN
    }
    return MovesSnapshot(session=session, tiles={t.index: t for t in tiles}, labels=labels)


def session_tiles_public(
    session: GameSession, names: list[str] | None = None
) -> list[dict[str, str]]:
    """The tile set as the client sees it: ``{"attribute": name}`` or ``{"token": t}``.

    ``names`` is :func:`attribute_names` of the session, when the caller has read it.
    """
    play = session
    if names is None:
        names = attribute_names(play)
    codes = play.tile_codes
    tokens = dict(SessionTile.objects.filter(session=session).values_list("index", "token"))
    out = []
    for i, code in enumerate(codes):
        out.append({"token": tokens[i]} if code == engine.UNKNOWN else {"attribute": names[code]})
    return out


def attribute_names(play: GameSession) -> list[str]:
    """Attribute name of each engine code, in code order."""
    from crowdplatform.labels.models import Attribute

    by_id = dict(Attribute.objects.filter(pk__in=play.attribute_ids).values_list("pk", "name"))
    return [by_id[pk] for pk in play.attribute_ids]


def session_atlas(play: GameSession) -> Atlas:
    columns = play.atlas_columns
    count = len(play.tile_codes)
    return Atlas(
        name=play.atlas_name,
        tile_size=play.tile_size,
        columns=columns,
        rows=max(1, -(-count // columns)),
        count=count,
    )


def session_payload(session: GameSession) -> dict[str, Any]:
    """Everything the page needs to play or resync a session (the verified state included)."""
    play = session
    atlas = session_atlas(play)
    names = attribute_names(play)
    state = json.loads(play.state_json)
    info = engine.level_info(play.level)
    return {
        "id": session.pk,
        "status": session.status,
        "attribute_group": session.attribute_group.name,
        "seed": session.seed,
        "start_level": play.start_level,
        "board": {"columns": engine.COLS, "rows": engine.ROWS},
        "tiles": session_tiles_public(session, names),
        "attributes": names,
        "atlas": {
            "url": atlas.url,
            "tile_size": atlas.tile_size,
            "columns": atlas.columns,
            "rows": atlas.rows,
            "width": atlas.width,
            "height": atlas.height,
        },
        "level": play.level,
        "level_info": info,
        "target": info["target"],
        "error_limit": info["error_limit"],
        "boosters": info["boosters"],
        "phase": play.phase,
        "score": play.score,
        "total": play.total,
        "errors": play.errors,
        "matches": play.matches,
        "xp": play.xp,
        "refusals": play.refusals,
        "actions_verified": play.actions_verified,
        "digest": play.digest,
        "state": state,
        "created_at": session.created_at,
    }


def leaderboard() -> QuerySet[PlayerStats]:
    """Players who played, best first: XP, then total score, then who got there first."""
    order = [F("xp").desc(), F("total_score").desc(), F("player_id").asc()]
    return (
        PlayerStats.objects.filter(games__gt=0)
        .select_related("player", "player__profile")
        .annotate(rank=Window(RowNumber(), order_by=order))
        .order_by(*order)
    )


def display_name(user) -> str:
    profile = getattr(user, "profile", None)
    return profile.name if profile is not None else user.get_username()


def player_stats(user) -> PlayerStats:
    """The player's stats (unsaved defaults for someone who never played)."""
    return PlayerStats.objects.filter(player=user).first() or PlayerStats(player=user)


def player_rank(stats: PlayerStats) -> int | None:
    if stats.pk is None or stats.games == 0:
        return None
    better = PlayerStats.objects.filter(games__gt=0).filter(
        Q(xp__gt=stats.xp)
        | Q(xp=stats.xp, total_score__gt=stats.total_score)
        | Q(xp=stats.xp, total_score=stats.total_score, player_id__lt=stats.player_id)
    )
    return better.count() + 1


def player_profile(user) -> dict[str, Any]:
    """Level, XP, unlocked boosters and the rest of a player's record."""
    stats = player_stats(user)
    return {
        "display_name": display_name(user),
        "level": stats.level,
        "xp": stats.xp,
        "games": stats.games,
        "total_score": stats.total_score,
        "best_score": stats.best_score,
        "matches": stats.matches,
        "reliability": round(stats.reliability, 3),
        "honeypot_matches": stats.honeypot_seen,
        "boosters": engine.level_info(stats.level)["boosters"],
        "next_start_level": min(stats.level, conf.start_level_cap()),
        "rank": player_rank(stats),
    }
