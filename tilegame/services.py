"""Writes of the game: creating a session, verifying submitted moves (Proof of Play),
recording what they prove, XP and player statistics.

Session creation (:func:`game_session_create`)
    From one attribute group (named by the player, else drawn at random among the
    playable platform groups): ``a_g`` attributes at random among those with ground truth
    (``TILEGAME_ATTRIBUTES_PER_GAME``, default 5), up to ``TILEGAME_IMAGES_PER_ATTRIBUTE``
    (5) known images each (:func:`tilegame.selectors.ground_truth_for_game`), up to
    ``TILEGAME_REQUESTS_PER_GAME`` (2) open requests
    (:func:`tilegame.selectors.open_requests_for_game`: hints that fit first, then closest
    to acceptance, then oldest) and honeypots: ground truth of a chosen attribute from the
    group's held-back pool (:func:`honeypot_pool_fill`; never drawn as a known tile), shown
    as unknown -- ``TILEGAME_HONEYPOTS_PER_GAME`` (2) in a session that starts past the
    training levels, ``TILEGAME_HONEYPOTS_IN_TRAINING`` (1) before, plus one per request
    slot left empty. The tiles are shuffled, unknown and honeypot tiles get fresh random
    tokens, the atlas is re-drawn for the session (:func:`tilegame.atlas.tile_perturb`),
    the seed is ``secrets.randbits(32)``. The engine keeps unknown tiles off the training levels, so
    requests only appear from level 3 on. A session starts at ``min(highest level the
    player reached, TILEGAME_START_LEVEL_CAP)`` (3): new players train first, trained
    players start where requests appear. The player's other active sessions are closed
    (``replaced``).

Move submission (:func:`game_moves_submit`), the protocol
    The server keeps per session the last verified state (canonical JSON), the number V
    of verified actions and their digest. The client sends ``{seed, start, actions,
    digest}``: ``start`` is the index of its first action in the session's action log,
    ``digest`` its state digest after them. The server reads the session once, without
    a lock and outside any transaction, and checks:

    1. the session must be active (409 ``session_finished``) and the seed the session's
       (422 ``wrong_seed``); ``start > V`` is a gap (409 ``out_of_sync``, not counted);
    2. actions before V must equal the verified log (422 ``history_mismatch``); if
       nothing is new, the call is a no-op (idempotent) and changes nothing;
    3. plausibility: the new actions must fit the session's move budget, a token bucket
       (:func:`tilegame.selectors.action_budget`): it holds at most ``TILEGAME_ACTION_BURST`` (40) actions,
       refills at ``TILEGAME_ACTIONS_PER_SECOND`` (3) per second and every accepted
       action spends one, so idle time is not banked (429 ``too_fast``, nothing spent);
    4. only the new actions are replayed, from the stored state (cost proportional to
       them): an illegal action is refused with the engine's code (422, ``index`` into the
       submitted list); the digest after them must equal the client's (422
       ``digest_mismatch``).

    Only then is anything written, in one transaction: the new state by a conditional
    ``UPDATE`` of the session (only if it still has the V actions and the digest that
    were replayed; it takes the session's row lock, first of all locks), the batch's
    unknown-tile matches through
    :func:`crowdplatform.labels.services.matches.matches_record` (dedupe key = the
    action's index in the session; labels locked in ascending id order), each honeypot
    match as a :class:`HoneypotResult` (never a label match), the batch log row, XP and
    statistics (one ``UPDATE … SET x = x + …``). If the session moved on between the read
    and the update (a concurrent resubmission), nothing was written and the submission
    is checked again with the session row locked (``FOR UPDATE``), which is also how
    every refusal is decided and recorded. Level completion and loss come from the
    replay alone; a lost level finishes the session. A refusal writes only its
    :class:`RefusedSubmission` and bumps the session's refusal counter;
    ``TILEGAME_MAX_REFUSALS`` (10) refusals close the session. Someone else's session is
    "not found" and counts nothing.

    Cost: at most 5 statements for a verified batch plus 2 per match it records (the
    read, the session, the batch log, the statistics; per label with new matches its
    update, then one insert of the matches and one upsert of their counts; one insert of
    the honeypot results), besides the transaction's ``BEGIN`` and ``COMMIT``
    (``tests/tilegame/test_move_queries.py``).

XP and statistics
    XP of a batch = the points of its cleared chains + ``TILEGAME_LEVEL_XP`` (100) per
    level cleared. The player's level is the highest level reached (a cleared level
    reaches the next one); the boosters unlocked are the engine's for that level.
    Reliability = (correct honeypot matches + 1) / (honeypot matches + 2).
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass, field
from datetime import datetime
from random import Random, SystemRandom
from typing import Any

from django.db import connections, router, transaction
from django.db.models import Exists, F, OuterRef
from django.utils import timezone

from crowdplatform.core.errors import Conflict, InvalidInput, NotFound, RateLimited, Unprocessable
from crowdplatform.labels.models import Attribute, AttributeGroup, Label
from crowdplatform.labels.selectors import (
    ground_truth_for_game,
    open_requests_for_game,
    playable_attributes,
)
from crowdplatform.labels.services.matches import (
    MatchClaim,
    matches_preview,
    matches_record,
)
from tilegame import conf, engine
from tilegame.atlas import atlas_build
from tilegame.models import (
    GameSession,
    HeldBackLabel,
    HoneypotResult,
    MoveBatch,
    PlayerStats,
    RefusedSubmission,
    SessionTile,
)
from tilegame.selectors import (
    MovesSnapshot,
    action_budget,
    group_is_playable,
    held_back_ids,
    honeypot_pool,
    honeypot_pool_rows,
    honeypots_for_session,
    playable_groups,
    session_for_moves,
)


class GameUnavailable(Conflict):
    """No session can be made: no attribute group is playable yet."""

    default_code = "no_playable_group"


class GroupNotPlayable(InvalidInput, GameUnavailable):
    """The named group cannot be played (too little ground truth)."""


class MoveRefused(Unprocessable):
    """A submission that does not replay (``code`` says why, ``index`` where).

    The subclasses say what kind of refusal it is (the API's status follows from that):
    :class:`MoveConflict` (out of sync, finished session) and :class:`MoveTooFast`.
    """

    def __init__(
        self, code: str, detail: str, *, index: int | None = None, counted: bool = True
    ) -> None:
        super().__init__(detail, code=code)
        self.index = index
        self.counted = counted
        self.refusals = 0
        self.session_status = ""

    def body(self) -> dict[str, Any]:
        return {
            "detail": self.detail,
            "code": self.code,
            "index": self.index,
            "refusals": self.refusals,
            "status": self.session_status,
        }


class MoveConflict(Conflict, MoveRefused):
    """The session is not where the submission assumes (finished, or fewer actions verified)."""


class MoveTooFast(RateLimited, MoveRefused):
    """More actions than a person plays in the time the session has run."""


class SessionNotFound(NotFound):
    """Not a session of this player."""

    def __init__(self, session_id: object) -> None:
        super().__init__("Not found.")


# --- session creation --------------------------------------------------------------------


@dataclass
class _Tile:
    kind: str
    label: Label
    attribute: Attribute | None
    token: str = field(default_factory=lambda: secrets.token_urlsafe(18))


def _choose_group(group: AttributeGroup | None, rng: Random) -> AttributeGroup:
    if group is not None:
        if not group_is_playable(group):
            raise GroupNotPlayable(
                f"The group {group.name!r} has too little ground truth to play.",
                field="attribute_group",
            )
        return group
    groups = playable_groups()
    if not groups:
        raise GameUnavailable("No attribute group has enough ground truth to play yet.")
    return rng.choice(groups)


def honeypot_pool_fill(group: AttributeGroup) -> int:
    """Hold back ground truth of ``group`` for honeypots until every attribute holds
    :func:`tilegame.selectors.honeypot_pool_target` of its ground-truth labels; return
    how many were added.

    Labels never shown as a known tile come first (newest first), so ground truth added
    later joins the pool before any session shows it; a label shown as known before the
    pool existed is taken only when nothing else is left (once: a held-back label is
    never drawn as known again). Called before every session is drawn (one query when
    nothing is short); concurrent calls may both add a label (never the same one twice).
    """
    short = [(r, r.target - r.held_back) for r in honeypot_pool_rows(group)]
    short = [(r, n) for r, n in short if n > 0]
    if not short:
        return 0
    shown = SessionTile.objects.filter(label=OuterRef("pk"), kind=SessionTile.Kind.KNOWN)
    rows = []
    for row, need in short:
        ids = (
            Label.objects.filter(
                group=group,
                attribute_id=row.attribute_id,
                status=Label.Status.GROUND_TRUTH,
                held_back__isnull=True,
            )
            .annotate(shown=Exists(shown))
            .order_by("shown", "-created_at", "-id")
            .values_list("pk", flat=True)[:need]
        )
        rows += [HeldBackLabel(label_id=i, group=group, attribute_id=row.attribute_id) for i in ids]
    HeldBackLabel.objects.bulk_create(rows, ignore_conflicts=True)
    return len(rows)


def _known_tiles(
    group: AttributeGroup,
    chosen: list[Attribute],
    pool: dict[int, list[int]],
    held: set[int],
    rng: Random,
) -> dict[Attribute, list[Label]]:
    """Up to ``TILEGAME_IMAGES_PER_ATTRIBUTE`` known labels per chosen attribute, none of
    them held back: a uniform sample of the rest (a sample larger by the attribute's
    held-back labels, with those dropped)."""
    per = conf.images_per_attribute()
    extra = max((len(pool.get(a.pk, ())) for a in chosen), default=0)
    drawn = ground_truth_for_game(group, chosen, per + extra, rng=rng)
    return {a: [x for x in labels if x.pk not in held][:per] for a, labels in drawn.items()}


def _draw_tiles(group: AttributeGroup, rng: Random, *, honeypots: int = 1) -> list[_Tile]:
    """The session's tile set: known tiles, requests, and ``honeypots`` honeypots from the
    held-back pool (more where request slots stay empty, so a session shows as many
    unknown tiles whatever the queue holds); shuffled."""
    honeypot_pool_fill(group)
    pool = honeypot_pool(group)
    held = held_back_ids(group)
    candidates = playable_attributes(group=group)
    chosen = rng.sample(candidates, min(conf.attributes_per_game(), len(candidates)))
    if pool and chosen and not any(a.pk in pool for a in chosen):
        # some attribute on the board must have a honeypot to offer
        chosen[rng.randrange(len(chosen))] = rng.choice([a for a in candidates if a.pk in pool])
    known = _known_tiles(group, chosen, pool, held, rng)
    chosen = [a for a in chosen if known.get(a)]
    tiles = [_Tile("known", label, attr) for attr, labels in known.items() for label in labels]
    used = {t.label.pk for t in tiles}
    requests = open_requests_for_game(group, chosen, conf.requests_per_game(), rng=rng)
    for label in requests:
        tiles.append(_Tile("unknown", label, None))
        used.add(label.pk)
    offered = [i for a in chosen for i in pool.get(a.pk, []) if i not in used]
    slots = honeypots + conf.requests_per_game() - len(requests)
    picks = rng.sample(offered, min(slots, len(offered)))
    for label in Label.objects.filter(pk__in=picks).select_related("image", "attribute"):
        tiles.append(_Tile("honeypot", label, label.attribute))
    rng.shuffle(tiles)
    return tiles


def _stats_for_update(player) -> PlayerStats:
    stats = PlayerStats.objects.select_for_update().filter(player=player).first()
    if stats is None:
        PlayerStats.objects.get_or_create(player=player)
        stats = PlayerStats.objects.select_for_update().get(player=player)
    return stats


def game_session_create(
    *, player, group: AttributeGroup | None = None, rng: Random | None = None
) -> GameSession:
    """A new session for ``player`` (see the module docstring for what it holds)."""
    rng = rng or SystemRandom()
    group = _choose_group(group, rng)
    level = PlayerStats.objects.filter(player=player).values_list("level", flat=True).first()
    honeypots = honeypots_for_session(min(level or 1, conf.start_level_cap()))
    tiles = _draw_tiles(group, rng, honeypots=honeypots)
    public = [
        {"token": t.token} if t.kind != "known" else {"attribute": t.attribute.name} for t in tiles
    ]
    codes, names = engine.encode_tiles(public)
    by_name = {a.name: a.pk for a in group.attributes.all()}
    atlas = atlas_build(
        labels=[t.label for t in tiles],
        tile_size=conf.tile_size(),
        variant=secrets.randbits(64),  # re-encoded per session: no pixel hash repeats
    )
    seed = secrets.randbits(32)
    now = timezone.now()
    with transaction.atomic():
        # Lock order (docs/architecture.md): the player's sessions, then their stats, as
        # game_moves_submit does (session, labels, stats), so the two never deadlock.
        for old in (
            GameSession.objects.select_for_update()
            .filter(player=player, status=GameSession.Status.ACTIVE)
            .order_by("pk")
        ):
            _close(old, GameSession.Closed.REPLACED, GameSession.Status.ABANDONED, now)
        stats = _stats_for_update(player)
        start_level = min(stats.level, conf.start_level_cap())
        state = engine.new_game(seed, codes, start_level)
        session = GameSession.objects.create(
            player=player,
            attribute_group=group,
            seed=seed,
            start_level=start_level,
            tile_codes=codes,
            attribute_ids=[by_name[n] for n in names],
            state_json=engine.state_to_json(state),
            digest=engine.digest(state),
            level=state.level,
            atlas_name=atlas.name,
            atlas_columns=atlas.columns,
            tile_size=atlas.tile_size,
        )
        SessionTile.objects.bulk_create(
            SessionTile(
                session=session,
                index=i,
                kind=t.kind,
                label=t.label,
                attribute=t.attribute,
                token=t.token,
            )
            for i, t in enumerate(tiles)
        )
        PlayerStats.objects.filter(pk=stats.pk).update(games=F("games") + 1)
    return session


def _close(session: GameSession, reason: str, status: str, now: datetime) -> None:
    session.status = status
    session.closed_reason = reason
    session.finished_at = now
    session.save(update_fields=["status", "closed_reason", "finished_at", "updated_at"])


# --- move submission ---------------------------------------------------------------------


@dataclass
class MovesOutcome:
    """What :func:`game_moves_submit` verified and recorded (``stats``: the player's XP and
    level after the batch, ``None`` when nothing was new)."""

    session: GameSession
    play: GameSession
    new_actions: int = 0
    results: list[dict[str, Any]] = field(default_factory=list)
    recorded: int = 0
    honeypots: int = 0
    xp_gained: int = 0
    duplicate: bool = False
    stats: PlayerStats | None = None


def _canonical(value: Any) -> str:
    return engine.canonical_json(value)


def _verified_log(session: GameSession, start: int, stop: int) -> list[Any]:
    """Verified actions ``start .. stop - 1`` from the batch log."""
    out: list[Any] = []
    batches = MoveBatch.objects.filter(session=session, end__gt=start, start__lt=stop)
    for batch in batches.order_by("start"):
        for k, action in enumerate(batch.actions):
            if start <= batch.start + k < stop:
                out.append(action)
    return out


def _check(
    session: GameSession,
    *,
    seed: Any,
    start: int,
    actions: list[Any],
    digest: str,
    now: datetime,
) -> tuple[list[Any], engine.GameState | None, list[dict[str, Any]]]:
    """Verify a submission; return (new actions, new state, results) or raise MoveRefused."""
    if session.status != GameSession.Status.ACTIVE:
        raise MoveConflict("session_finished", "This session has ended.")
    if seed != session.seed:
        raise MoveRefused("wrong_seed", "The seed is not this session's.")
    verified = session.actions_verified
    if start > verified:
        raise MoveConflict(
            "out_of_sync",
            f"Only {verified} actions are verified; send the actions from there.",
            counted=False,
        )
    overlap = min(verified - start, len(actions))
    if overlap > 0:
        log = _verified_log(session, start, start + overlap)
        for k, (mine, theirs) in enumerate(zip(log, actions[:overlap], strict=True)):
            if _canonical(mine) != _canonical(theirs):
                raise MoveRefused(
                    "history_mismatch",
                    "These actions differ from the ones already verified.",
                    index=k,
                )
    tail = actions[overlap:]
    if not tail:
        if start + len(actions) == verified and digest != session.digest:
            raise MoveRefused("digest_mismatch", "The digest does not match the verified state.")
        return [], None, []
    budget = action_budget(session, now)
    if len(tail) > budget + 1e-9:
        raise MoveTooFast(
            "too_fast",
            f"{len(tail)} new actions at once is more than a person plays: the budget "
            f"allows {int(budget + 1e-9)} now, refilling at {conf.actions_per_second():g} "
            f"per second up to {conf.action_burst()}.",
        )
    try:
        state, results = engine.replay(
            session.seed,
            session.tile_codes,
            tail,
            from_state=engine.state_from_json(session.state_json),
        )
    except engine.ReplayError as exc:
        index = None if exc.index is None else overlap + exc.index
        raise MoveRefused(exc.code, exc.detail or exc.code, index=index) from exc
    if engine.digest(state) != digest:  # the server's replay, not the client's claim
        raise MoveRefused(
            "digest_mismatch", "The digest after these actions is not the server's replay."
        )
    return tail, state, [dict(r) for r in results]


def _claims(
    snap: MovesSnapshot, results: list[dict[str, Any]], base: int, now: datetime
) -> tuple[list[MatchClaim], list[dict[str, Any]]]:
    """The batch's matches: claims on label requests, and honeypot result rows (no query)."""
    session = snap.session
    attribute_ids = session.attribute_ids
    claims: list[MatchClaim] = []
    honeypots: list[dict[str, Any]] = []
    for k, result in enumerate(results):
        match = result.get("match")
        if not match:
            continue
        tile = snap.tiles.get(match["tile"])
        if tile is None:  # a known tile cannot be "matched"; the engine never says so
            continue
        attribute_id = attribute_ids[match["attribute"]]
        index = base + k
        if tile.kind == SessionTile.Kind.UNKNOWN:
            claims.append(MatchClaim(tile.label_id, attribute_id, f"a{index}"))
        elif tile.kind == SessionTile.Kind.HONEYPOT:
            honeypots.append(
                {
                    "session": session.pk,
                    "player": session.player_id,
                    "label": tile.label_id,
                    "attribute": attribute_id,
                    "correct": attribute_id == tile.attribute_id,
                    "action_index": index,
                    "created_at": now,
                }
            )
    claims.sort(key=lambda c: (c.label_id, int(c.dedupe_key[1:])))
    return claims, honeypots


# The hot path of the game writes with SQL built once from the models' _meta (building
# the same statements with the ORM on every batch cost more than running them).
_STATS_SQL = (
    "UPDATE {table} SET xp = xp + %s, "
    "level = CASE WHEN level > %s THEN level ELSE %s END, "
    "total_score = CASE WHEN total_score + %s > 0 THEN total_score + %s ELSE 0 END, "
    "best_score = CASE WHEN best_score > %s THEN best_score ELSE %s END, "
    "matches = matches + %s, images_labelled = images_labelled + %s, "
    "honeypot_seen = honeypot_seen + %s, "
    "honeypot_correct = honeypot_correct + %s, {reliability}updated_at = %s "
    "WHERE player_id = %s RETURNING xp, level"
)
# (correct + 1) / (seen + 2), from the row's values before this update
_RELIABILITY_SQL = "reliability = (honeypot_correct + %s) / (honeypot_seen + %s), "


def _write_connection(model):
    return connections[router.db_for_write(model)]


def _sql_update(model, values: dict[str, Any], where: dict[str, Any]) -> int:
    """``UPDATE`` of ``model`` setting ``values`` where every ``where`` field equals its
    value; return the number of rows changed."""
    connection = _write_connection(model)
    qn, meta = connection.ops.quote_name, model._meta
    sets, params = [], []
    for name, value in values.items():
        f = meta.get_field(name)
        sets.append(f"{qn(f.column)} = %s")
        params.append(f.get_db_prep_save(value, connection))
    conditions = []
    for name, value in where.items():
        f = meta.get_field(name)
        conditions.append(f"{qn(f.column)} = %s")
        params.append(f.get_db_prep_value(value, connection, prepared=False))
    query = "UPDATE {} SET {} WHERE {}".format(  # noqa: S608 (quoted names; values as parameters)
        qn(meta.db_table), ", ".join(sets), " AND ".join(conditions)
    )
    with connection.cursor() as cursor:
        cursor.execute(query, params)
        return cursor.rowcount


def _sql_insert(model, *rows: dict[str, Any]) -> None:
    """``INSERT`` rows of ``model`` in one statement (fields by name, foreign keys as ids;
    every row names the same fields)."""
    connection = _write_connection(model)
    qn, meta = connection.ops.quote_name, model._meta
    fields = [meta.get_field(name) for name in rows[0]]
    params = [f.get_db_prep_save(row[f.name], connection) for row in rows for f in fields]
    marks = "(" + ", ".join(["%s"] * len(fields)) + ")"
    query = "INSERT INTO {} ({}) VALUES {}".format(  # noqa: S608 (as above)
        qn(meta.db_table), ", ".join(qn(f.column) for f in fields), ", ".join([marks] * len(rows))
    )
    with connection.cursor() as cursor:
        cursor.execute(query, params)


def _stats_add(
    player,
    *,
    xp: int,
    reached: int,
    score: int,
    best: int,
    matches: int,
    labelled: int,
    seen: int,
    right: int,
) -> PlayerStats:
    """Add a batch to the player's statistics in one ``UPDATE … SET x = x + …``."""
    connection = _write_connection(PlayerStats)
    now = PlayerStats._meta.get_field("updated_at").get_db_prep_save(timezone.now(), connection)
    reliability = _RELIABILITY_SQL if seen else ""
    query = _STATS_SQL.format(  # noqa: S608 (a quoted table name; values as parameters)
        table=connection.ops.quote_name(PlayerStats._meta.db_table), reliability=reliability
    )
    params: list[Any] = [xp, reached, reached, score, score, best, best, matches, labelled]
    params += [seen, right]
    if seen:
        params += [right + 1.0, seen + 2.0]
    params += [now, player.pk]
    for _ in range(2):
        with connection.cursor() as cursor:
            cursor.execute(query, params)
            row = cursor.fetchone()
        if row is not None:
            return PlayerStats(player_id=player.pk, xp=row[0], level=row[1])
        # no statistics row yet (a session made outside game_session_create)
        PlayerStats.objects.get_or_create(player_id=player.pk)
    raise RuntimeError("no statistics row")


def _apply(
    snap: MovesSnapshot,
    player,
    tail: list[Any],
    state: engine.GameState,
    results: list[dict[str, Any]],
    now: datetime,
) -> MovesOutcome | None:
    """Write a verified batch; ``None`` if the session moved on since ``snap`` was read.

    Statements: the session's conditional ``UPDATE`` (it takes the session's row lock,
    first of all locks), the label system's batch (:func:`matches_record`: one
    ``UPDATE`` per label with new matches, the matches, the counts), the honeypot
    results, the batch log row and the player's statistics.
    """
    session = snap.session
    start = session.actions_verified
    before_total = session.total
    claims, honeypots = _claims(snap, results, start, now)
    predicted = (
        matches_preview(claims, snap.labels, player_id=player.pk, honeypots=snap.honeypots)
        if claims
        else 0
    )
    levels_cleared = sum(r["events"].count("level_cleared") for r in results)
    points = sum(r["points"] for r in results if r["kind"] == "clear")
    xp = points + conf.level_xp() * levels_cleared
    new_digest = engine.digest(state)  # equal to the client's, checked in _check
    fields: dict[str, Any] = {
        "state_json": engine.state_to_json(state),
        "digest": new_digest,
        "actions_verified": start + len(tail),
        "level": state.level,
        "phase": state.phase,
        "score": state.score,
        "total": state.total,
        "errors": state.errors,
        "matches": state.matches,
        "labels_matched": session.labels_matched + predicted,
        "xp": session.xp + xp,
        "action_budget": action_budget(session, now) - len(tail),
        "action_budget_at": now,
        "last_activity_at": now,
        "updated_at": now,
    }
    if state.phase == engine.OVER:
        fields.update(
            closed_reason=GameSession.Closed.GAME_OVER,
            finished_at=now,
            status=GameSession.Status.FINISHED,
        )
    where = {
        "id": session.pk,
        "status": GameSession.Status.ACTIVE,
        "actions_verified": start,
        "digest": session.digest,
    }
    if not _sql_update(GameSession, fields, where):
        return None
    for name, value in fields.items():
        setattr(session, name, value)

    recorded = 0
    if claims:
        outcome = matches_record(
            player=player,
            game_session=session,
            claims=claims,
            snapshots=snap.labels,
            keys_are_new=True,  # actions past the verified ones, under the session lock
            now=now,
            honeypots=snap.honeypots,  # probation: a new player's matches weigh nothing
        )
        recorded = outcome.recorded
        if recorded != predicted:  # a label changed meanwhile (accepted, capped)
            GameSession.objects.filter(pk=session.pk).update(
                labels_matched=F("labels_matched") + (recorded - predicted)
            )
            session.labels_matched += recorded - predicted
    if honeypots:
        _sql_insert(HoneypotResult, *honeypots)
    honey_right = sum(1 for h in honeypots if h["correct"])
    _sql_insert(
        MoveBatch,
        {
            "session": session.pk,
            "start": start,
            "end": start + len(tail),
            "actions": tail,
            "digest": new_digest,
            "points": state.total - before_total,
            "matches": sum(1 for r in results if r["match"]),
            "recorded": recorded,
            "created_at": now,
        },
    )
    stats = _stats_add(
        player,
        xp=xp,
        reached=state.level + (1 if state.phase == engine.CLEARED else 0),
        score=state.total - before_total,
        best=state.total,
        matches=recorded,
        labelled=sum(1 for r in results if r["match"]),
        seen=len(honeypots),
        right=honey_right,
    )
    return MovesOutcome(
        session=session,
        play=session,
        new_actions=len(tail),
        results=results,
        recorded=recorded,
        honeypots=len(honeypots),
        xp_gained=xp,
        stats=stats,
    )


def _refusal_record(
    session: GameSession, exc: MoveRefused, start: int, count: int, now: datetime
) -> None:
    """Record a refusal (the session row is locked by the caller)."""
    RefusedSubmission.objects.create(
        session=session,
        code=exc.code[:32],
        detail=exc.detail[:255],
        index=exc.index,
        start=start,
        actions=count,
    )
    if exc.counted:
        fields: dict[str, Any] = {"refusals": session.refusals + 1, "updated_at": now}
        if (
            fields["refusals"] >= conf.max_refusals()
            and session.status == GameSession.Status.ACTIVE
        ):
            fields.update(
                status=GameSession.Status.ABANDONED,
                closed_reason=GameSession.Closed.REFUSALS,
                finished_at=now,
            )
        GameSession.objects.filter(pk=session.pk).update(**fields)
        for name, value in fields.items():
            setattr(session, name, value)
    exc.refusals = session.refusals
    exc.session_status = session.status


def game_moves_submit(
    *,
    session_id: int,
    player,
    seed: int,
    start: int,
    actions: list[Any],
    digest: str,
    now: datetime | None = None,
) -> MovesOutcome:
    """Verify and record a batch of moves (see the module docstring for the protocol).

    The session is read and the batch replayed without a lock (one query, no
    transaction open during the replay); the writes then start with a conditional
    ``UPDATE`` of the session that only succeeds if it is still in the state that was
    replayed. If it moved on meanwhile (a concurrent resubmission), or the submission is
    refused, the submission is checked again with the session row locked, and a refusal
    is recorded under that lock.

    Raises
    ------
    SessionNotFound
        Not a session of ``player`` (nothing is counted).
    MoveRefused
        The submission does not replay; only the refusal was recorded.
    """
    now = now or timezone.now()
    try:  # stored as the engine reads them: 3.0 is 3 (the API has done this already)
        actions = [engine.normalise_action(a) for a in actions]
    except engine.ReplayError as exc:
        raise InvalidInput(f"An action holds {exc.detail}.", field="actions") from exc
    body = {"seed": seed, "start": start, "actions": actions, "digest": digest}
    snap = session_for_moves(player=player, session_id=session_id)
    if snap is None:
        raise SessionNotFound(session_id)
    try:
        tail, state, results = _check(snap.session, now=now, **body)
    except MoveRefused:
        return _submit_locked(session_id, player, body, now)
    if state is None:
        return MovesOutcome(session=snap.session, play=snap.session, duplicate=True)
    with transaction.atomic():
        outcome = _apply(snap, player, tail, state, results, now)
    if outcome is not None:
        return outcome
    return _submit_locked(session_id, player, body, now)


def _submit_locked(session_id: int, player, body: dict[str, Any], now: datetime) -> MovesOutcome:
    """:func:`game_moves_submit` with the session row locked from the start."""
    refused: MoveRefused | None = None
    with transaction.atomic():
        snap = session_for_moves(player=player, session_id=session_id, lock=True)
        if snap is None:
            raise SessionNotFound(session_id)
        try:
            tail, state, results = _check(snap.session, now=now, **body)
        except MoveRefused as exc:
            _refusal_record(snap.session, exc, body["start"], len(body["actions"]), now)
            refused = exc
        else:
            if state is None:
                return MovesOutcome(session=snap.session, play=snap.session, duplicate=True)
            outcome = _apply(snap, player, tail, state, results, now)
            if outcome is None:  # impossible while the row is locked
                raise RuntimeError("the locked session changed")
            return outcome
    raise refused
