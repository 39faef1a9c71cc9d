"""Reads of the game: which groups are playable, a player's sessions, the verified state a
client resyncs from, the leaderboard and the profile section.

A player sees only their own sessions: anyone else's is "not found". Nothing read here
for a player names a label, an image or a robot client: unknown and honeypot tiles are
the same opaque kind of token, tiles appear in a random order, and the player's counters
move alike for both (``images_labelled``). The honeypot pool (which ground-truth labels
are held back from the known tiles) is read here too.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from django.db import connections, router
from django.db.models import Count, F, Q, QuerySet, Window
from django.db.models.functions import RowNumber
from django.utils import timezone

from crowdplatform.labels.models import AttributeGroup, Label
from crowdplatform.labels.selectors import playable_attributes
from crowdplatform.labels.services.matches import (
    LabelSnapshot,
    label_snapshot_from,
    label_snapshot_sql,
)
from tilegame import conf, engine
from tilegame.atlas import Atlas
from tilegame.models import GameSession, HeldBackLabel, PlayerStats, SessionTile


def group_is_playable(group: AttributeGroup) -> bool:
    """A group is playable with ``TILEGAME_MIN_ATTRIBUTES`` attributes that have ground truth."""
    return len(playable_attributes(group=group)) >= conf.min_attributes()


def playable_groups() -> list[AttributeGroup]:
    """Platform groups a session may be drawn from when the player names none."""
    groups = AttributeGroup.objects.filter(owner__isnull=True).order_by("name", "id")
    return [g for g in groups if group_is_playable(g)]


# --- the honeypot pool (separate functions: the label system's gates compose with them) ---


def honeypot_pool_target(ground_truth: int) -> int:
    """How many of an attribute's ``ground_truth`` labels are held back for honeypots:
    ``ceil(TILEGAME_HONEYPOT_SHARE x n)``, at least 1 and at most ``n - 1`` (an attribute
    always keeps a known tile); none with fewer than 2."""
    if ground_truth < 2:
        return 0
    return min(ground_truth - 1, max(1, math.ceil(conf.honeypot_share() * ground_truth - 1e-9)))


@dataclass(frozen=True)
class PoolRow:
    """One attribute's share of its group's honeypot pool."""

    attribute_id: int
    name: str
    ground_truth: int
    held_back: int

    @property
    def target(self) -> int:
        return honeypot_pool_target(self.ground_truth)


def honeypot_pool_rows(group: AttributeGroup) -> list[PoolRow]:
    """Per attribute of ``group``: its ground-truth labels and how many are held back."""
    gt = Q(labels__status=Label.Status.GROUND_TRUTH, labels__group=group)
    rows = group.attributes.annotate(
        ground_truth=Count("labels", filter=gt, distinct=True),
        held=Count("labels", filter=gt & Q(labels__held_back__isnull=False), distinct=True),
    ).order_by("name", "id")
    return [PoolRow(a.pk, a.name, a.ground_truth, a.held) for a in rows]


def honeypot_pool(group: AttributeGroup) -> dict[int, list[int]]:
    """The group's honeypot pool: ids of held-back labels that are still ground truth, by
    attribute id (ascending ids)."""
    out: dict[int, list[int]] = {}
    rows = HeldBackLabel.objects.filter(
        group=group, label__status=Label.Status.GROUND_TRUTH
    ).values_list("attribute_id", "label_id")
    for attribute_id, label_id in rows.order_by("attribute_id", "label_id"):
        out.setdefault(attribute_id, []).append(label_id)
    return out


def held_back_ids(group: AttributeGroup) -> set[int]:
    """Every label of ``group`` held back for honeypots (never a known tile)."""
    return set(HeldBackLabel.objects.filter(group=group).values_list("label_id", flat=True))


def honeypots_for_session(start_level: int) -> int:
    """Honeypots a session should hold: ``TILEGAME_HONEYPOTS_PER_GAME`` once the session
    starts past the training levels, ``TILEGAME_HONEYPOTS_IN_TRAINING`` before."""
    if start_level > engine.TRAINING_LEVELS:
        return conf.honeypots_per_game()
    return conf.honeypots_in_training()


def honeypot_pool_warning(group: AttributeGroup, rows: list[PoolRow] | None = None) -> str:
    """Why sessions of ``group`` may get fewer honeypots than they should ("" if none):
    the pool holds fewer than a session needs, or an attribute has too little ground
    truth to hold one back."""
    rows = honeypot_pool_rows(group) if rows is None else rows
    playable = [r for r in rows if r.ground_truth >= 1]
    if not playable:
        return ""
    need = conf.honeypots_per_game()
    held = sum(r.held_back for r in playable)
    problems = []
    if held < need:
        problems.append(f"{held} held-back image{'s' if held != 1 else ''}, sessions need {need}")
    thin = [r.name for r in playable if r.ground_truth < 2]
    if thin:
        problems.append(
            "no honeypot possible for " + ", ".join(thin) + " (add a second ground-truth image)"
        )
    return "; ".join(problems)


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
    #: The player's honeypots (seen, right) before this batch: probation of new players.
    honeypots: tuple[int, int] = (0, 0)


_MOVES_SQL = (
    "SELECT {session}, t.{index} AS tile_index, t.kind AS tile_kind, "
    "t.label_id AS tile_label, t.attribute_id AS tile_attribute, {snapshot}, "
    "(SELECT CAST(ps.honeypot_seen AS TEXT) || ':' || CAST(ps.honeypot_correct AS TEXT) "
    "FROM {stats} ps WHERE ps.player_id = s.player_id) AS stats_honeypots "
    "FROM {sessions} s "
    "LEFT JOIN {tiles} t ON t.session_id = s.id AND t.kind <> %s "
    "LEFT JOIN {labels} l ON l.id = t.label_id "
    "WHERE s.id = %s AND s.player_id = %s ORDER BY t.{index}{lock}"
)


_CONVERTERS: dict[tuple[str, str], list[tuple[Any, list]]] = {}


def _converters(model, connection) -> list[tuple[Any, list]]:
    """Per concrete field of ``model``: (column expression, the converters Django applies)."""
    key = (model._meta.label, connection.alias)
    if key not in _CONVERTERS:
        _CONVERTERS[key] = _field_converters(model, connection)
    return _CONVERTERS[key]


def _field_converters(model, connection) -> list[tuple[Any, list]]:
    table = model._meta.db_table
    out = []
    for f in model._meta.concrete_fields:
        col = f.get_col(table)
        out.append((col, connection.ops.get_db_converters(col) + col.get_db_converters(connection)))
    return out


def _from_row(model, connection, converters, values: list[Any]):
    row = []
    for value, (col, funcs) in zip(values, converters, strict=True):
        for func in funcs:
            value = func(value, col, connection)
        row.append(value)
    return model.from_db(connection.alias, [f.attname for f in model._meta.concrete_fields], row)


def session_for_moves(*, player, session_id: int, lock: bool = False) -> MovesSnapshot | None:
    """The player's session for a move submission, read in one query (``None``: not theirs).

    One statement reads the session, its unknown and honeypot tiles and the label
    snapshots behind the unknown tiles (written as SQL: this is the hot path of the game,
    and building it with the ORM cost more than running it). Without ``lock`` nothing is
    locked (the submission's conditional update checks that the session did not move on
    meanwhile); with ``lock`` the session row is locked (``FOR UPDATE``; call it inside
    a transaction).
    """
    connection = connections[router.db_for_read(GameSession)]
    qn = connection.ops.quote_name
    fields = GameSession._meta.concrete_fields
    snap_columns, snap_params = label_snapshot_sql(
        connection, "l", "t.label_id", player_id=player.pk
    )
    session_columns = ", ".join(f"s.{qn(f.column)}" for f in fields)
    lock_clause = (
        " FOR UPDATE OF s" if lock and connection.features.has_select_for_update_of else ""
    )
    query = _MOVES_SQL.format(  # noqa: S608 (names quoted from _meta; values are parameters)
        session=session_columns,
        index=qn("index"),
        snapshot=snap_columns,
        sessions=qn(GameSession._meta.db_table),
        tiles=qn(SessionTile._meta.db_table),
        labels=qn(Label._meta.db_table),
        stats=qn(PlayerStats._meta.db_table),
        lock=lock_clause,
    )
    params = [*snap_params, SessionTile.Kind.KNOWN, session_id, player.pk]
    with connection.cursor() as cursor:
        cursor.execute(query, params)
        names = [c[0] for c in cursor.description]
        rows = cursor.fetchall()
    if not rows:
        return None
    n = len(fields)
    session = _from_row(GameSession, connection, _converters(GameSession, connection), rows[0][:n])
    tiles: dict[int, SessionTile] = {}
    labels: dict[int, LabelSnapshot] = {}
    honeypots = rows[0][names.index("stats_honeypots")] or "0:0"
    seen, _, right = honeypots.partition(":")
    for values in rows:
        row = dict(zip(names[n:], values[n:], strict=True))
        if row["tile_index"] is None:  # a tile set of known tiles only
            continue
        tile = SessionTile(
            session_id=session.pk,
            index=row["tile_index"],
            kind=row["tile_kind"],
            label_id=row["tile_label"],
            attribute_id=row["tile_attribute"],
        )
        tiles[tile.index] = tile
        if tile.kind == SessionTile.Kind.UNKNOWN:
            labels[tile.label_id] = label_snapshot_from(row, tile.label_id)
    return MovesSnapshot(
        session=session, tiles=tiles, labels=labels, honeypots=(int(seen), int(right))
    )


def action_budget(session: GameSession, now: datetime) -> float:
    """The actions ``session`` may send at ``now``: a token bucket of
    ``TILEGAME_ACTION_BURST`` tokens refilled at ``TILEGAME_ACTIONS_PER_SECOND`` and never
    above the burst, so idle time cannot be banked. A new session's bucket is full
    (``action_budget_at`` empty); every accepted batch spends one token per new action."""
    burst = float(conf.action_burst())
    if session.action_budget_at is None:
        return burst
    idle = max((now - session.action_budget_at).total_seconds(), 0.0)
    return min(burst, session.action_budget + conf.actions_per_second() * idle)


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
        "move_budget": {
            "burst": conf.action_burst(),
            "per_second": conf.actions_per_second(),
            "available": int(action_budget(session, timezone.now()) + 1e-9),
        },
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
        # one counter for requests and honeypots alike: nothing here moves differently
        # for a honeypot (reliability and the split counters stay in the admin)
        "images_labelled": stats.images_labelled,
        "boosters": engine.level_info(stats.level)["boosters"],
        "next_start_level": min(stats.level, conf.start_level_cap()),
        "rank": player_rank(stats),
    }
