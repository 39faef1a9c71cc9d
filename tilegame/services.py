"""Writes of the game: creating a session, verifying submitted moves (Proof of Play),
recording what they prove, XP and player statistics.

Session creation (:func:`game_session_create`)
    From one attribute group (named by the player, else drawn at random among the
    playable platform groups): ``a_g`` attributes at random among those with ground truth
    (``TILEGAME_ATTRIBUTES_PER_GAME``, default 5), up to ``TILEGAME_IMAGES_PER_ATTRIBUTE``
    (5) known images each (:func:`tilegame.selectors.ground_truth_for_game`), up to
    ``TILEGAME_REQUESTS_PER_GAME`` (2) open requests
    (:func:`tilegame.selectors.open_requests_for_game`: hints that fit first, then closest
    to acceptance, then oldest) and ``TILEGAME_HONEYPOTS_PER_GAME`` (1) honeypot: a known
    image of a chosen attribute that is *not* among the known tiles, shown as unknown. The
    tiles are shuffled, unknown and honeypot tiles get fresh random tokens, the seed is
    ``secrets.randbits(32)``. The engine keeps unknown tiles off the training levels, so
    requests only appear from level 3 on. A session starts at ``min(highest level the
    player reached, TILEGAME_START_LEVEL_CAP)`` (3): new players train first, trained
    players start where requests appear. The player's other active sessions are closed
    (``replaced``).

Move submission (:func:`game_moves_submit`), the protocol
    The server keeps per session the last verified state (canonical JSON), the number V
    of verified actions and their digest. The client sends ``{seed, start, actions,
    digest}``: ``start`` is the index of its first action in the session's action log,
    ``digest`` its state digest after them. Under the session row lock
    (``select_for_update``):

    1. the session must be active (409 ``session_finished``) and the seed the session's
       (422 ``wrong_seed``); ``start > V`` is a gap (409 ``out_of_sync``, not counted);
    2. actions before V must equal the verified log (422 ``history_mismatch``); if
       nothing is new, the call is a no-op (idempotent) and changes nothing;
    3. plausibility: V + new actions <= ``TILEGAME_ACTION_BURST`` (40) +
       ``TILEGAME_ACTIONS_PER_SECOND`` (3) x seconds since the session was created
       (429 ``too_fast``);
    4. only the new actions are replayed, from the stored state (cost proportional to
       them): an illegal action is refused with the engine's code (422, ``index`` into the
       submitted list); the digest after them must equal the client's (422
       ``digest_mismatch``).

    Only then is anything written: the batch, the new state, each unknown-tile match
    through :func:`tilegame.services.match_record` (dedupe key = the action's index in the
    session, in ascending label order), each honeypot match as a :class:`HoneypotResult`
    (never a label match), XP and statistics. Level completion and loss come from the
    replay alone; a lost level finishes the session. A refusal writes only its
    :class:`RefusedSubmission` and bumps the session's refusal counter;
    ``TILEGAME_MAX_REFUSALS`` (10) refusals close the session. Someone else's session is
    "not found" and counts nothing.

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

from django.db import transaction
from django.db.models import F
from django.utils import timezone

from crowdplatform.core.errors import Conflict, InvalidInput, NotFound, RateLimited, Unprocessable
from crowdplatform.labels.models import Attribute, AttributeGroup, Label
from crowdplatform.labels.selectors import (
    ground_truth_for_game,
    open_requests_for_game,
    playable_attributes,
)
from crowdplatform.labels.services import match_record
from tilegame import conf, engine
from tilegame.atlas import atlas_build
from tilegame.models import (
    GameSession,
    HoneypotResult,
    MoveBatch,
    PlayerStats,
    RefusedSubmission,
    SessionTile,
)
from tilegame.selectors import group_is_playable, playable_groups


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


def _draw_tiles(group: AttributeGroup, rng: Random) -> list[_Tile]:
    candidates = playable_attributes(group=group)
    chosen = rng.sample(candidates, min(conf.attributes_per_game(), len(candidates)))
    known = ground_truth_for_game(group, chosen, conf.images_per_attribute(), rng=rng)
    tiles = [_Tile("known", label, attr) for attr, labels in known.items() for label in labels]
    used = {t.label.pk for t in tiles}
    for label in open_requests_for_game(group, chosen, conf.requests_per_game()):
        tiles.append(_Tile("unknown", label, None))
        used.add(label.pk)
    pool = list(
        Label.objects.filter(group=group, status__in=Label.KNOWN, attribute__in=chosen)
        .exclude(pk__in=used)
        .values_list("pk", flat=True)
    )
    honeypots = rng.sample(pool, min(conf.honeypots_per_game(), len(pool)))
    for label in Label.objects.filter(pk__in=honeypots).select_related("image", "attribute"):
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
    tiles = _draw_tiles(group, rng)
    public = [
        {"token": t.token} if t.kind != "known" else {"attribute": t.attribute.name} for t in tiles
    ]
    codes, names = engine.encode_tiles(public)
    by_name = {a.name: a.pk for a in group.attributes.all()}
    atlas = atlas_build(labels=[t.label for t in tiles], tile_size=conf.tile_size())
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
    """What :func:`game_moves_submit` verified and recorded."""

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
    play: GameSession,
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
    verified = play.actions_verified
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
        if start + len(actions) == verified and digest != play.digest:
            raise MoveRefused("digest_mismatch", "The digest does not match the verified state.")
        return [], None, []
    elapsed = max((now - session.created_at).total_seconds(), 0.0)
    allowed = conf.action_burst() + conf.actions_per_second() * elapsed
    if verified + len(tail) > allowed:
        raise MoveTooFast(
            "too_fast",
            f"{verified + len(tail)} actions in {elapsed:.0f} s is more than a person plays.",
        )
    try:
        state, results = engine.replay(
            session.seed, play.tile_codes, tail, from_state=engine.state_from_json(play.state_json)
        )
    except engine.ReplayError as exc:
        index = None if exc.index is None else overlap + exc.index
        raise MoveRefused(exc.code, exc.detail or exc.code, index=index) from exc
    if engine.digest(state) != digest:  # the server's replay, not the client's claim
        raise MoveRefused(
            "digest_mismatch", "The digest after these actions is not the server's replay."
        )
    return tail, state, [dict(r) for r in results]


def _record_matches(
    session: GameSession, play: GameSession, results: list[dict[str, Any]]
) -> tuple[int, int, int]:
    """Record the batch's matches; return (recorded, honeypot matches, honeypots right)."""
    if not any(r.get("match") for r in results):
        return 0, 0, 0
    tiles = {t.index: t for t in SessionTile.objects.filter(session=session)}
    attribute_ids = play.attribute_ids
    attributes = Attribute.objects.in_bulk(attribute_ids)
    unknown: list[tuple[int, int, Attribute]] = []
    honey_seen = honey_right = 0
    base = play.actions_verified
    for k, result in enumerate(results):
        match = result.get("match")
        if not match:
            continue
        tile = tiles[match["tile"]]
        attribute = attributes[attribute_ids[match["attribute"]]]
        index = base + k
        if tile.kind == SessionTile.Kind.UNKNOWN:
            unknown.append((tile.label_id, index, attribute))
        elif tile.kind == SessionTile.Kind.HONEYPOT:
            correct = attribute.pk == tile.attribute_id
            _, created = HoneypotResult.objects.get_or_create(
                session=session,
                action_index=index,
                defaults={
                    "player_id": session.player_id,
                    "label_id": tile.label_id,
                    "attribute": attribute,
                    "correct": correct,
                },
            )
            if created:
                honey_seen += 1
                honey_right += int(correct)
    recorded = 0
    for label_id, index, attribute in sorted(unknown, key=lambda u: (u[0], u[1])):
        outcome = match_record(
            label=label_id,
            attribute=attribute,
            player=session.player,
            game_session=session,
            dedupe_key=f"a{index}",
        )
        recorded += int(outcome.recorded)
    return recorded, honey_seen, honey_right


def _apply(
    session: GameSession,
    play: GameSession,
    tail: list[Any],
    state: engine.GameState,
    results: list[dict[str, Any]],
    now: datetime,
) -> MovesOutcome:
    start = play.actions_verified
    before_total = play.total
    recorded, honey_seen, honey_right = _record_matches(session, play, results)
    levels_cleared = sum(r["events"].count("level_cleared") for r in results)
    points = sum(r["points"] for r in results if r["kind"] == "clear")
    xp = points + conf.level_xp() * levels_cleared
    new_digest = engine.digest(state)  # equal to the client's, checked in _check
    MoveBatch.objects.create(
        session=session,
        start=start,
        end=start + len(tail),
        actions=tail,
        digest=new_digest,
        points=state.total - before_total,
        matches=sum(1 for r in results if r["match"]),
        recorded=recorded,
    )
    play.state_json = engine.state_to_json(state)
    play.digest = new_digest
    play.actions_verified = start + len(tail)
    play.level, play.phase, play.score = state.level, state.phase, state.score
    play.total, play.errors, play.matches = state.total, state.errors, state.matches
    play.labels_matched += recorded
    play.xp += xp
    if state.phase == engine.OVER:
        play.closed_reason = GameSession.Closed.GAME_OVER
        play.finished_at = now
        session.status = GameSession.Status.FINISHED
    session.last_activity_at = now
    session.save(
        update_fields=[
            "state_json",
            "digest",
            "actions_verified",
            "level",
            "phase",
            "score",
            "total",
            "errors",
            "matches",
            "labels_matched",
            "xp",
            "closed_reason",
            "finished_at",
            "updated_at",
            "status",
            "last_activity_at",
        ]
    )

    stats = _stats_for_update(session.player)
    reached = state.level + (1 if state.phase == engine.CLEARED else 0)
    stats.xp += xp
    stats.level = max(stats.level, reached)
    stats.total_score = max(stats.total_score + state.total - before_total, 0)
    stats.best_score = max(stats.best_score, state.total)
    stats.matches += recorded
    stats.honeypot_seen += honey_seen
    stats.honeypot_correct += honey_right
    stats.reliability = (stats.honeypot_correct + 1) / (stats.honeypot_seen + 2)
    stats.save()
    return MovesOutcome(
        session=session,
        play=play,
        new_actions=len(tail),
        results=results,
        recorded=recorded,
        honeypots=honey_seen,
        xp_gained=xp,
        stats=stats,
    )


def _refusal_record(
    session: GameSession, play: GameSession, exc: MoveRefused, start: int, count: int
) -> None:
    RefusedSubmission.objects.create(
        session=session,
        code=exc.code[:32],
        detail=exc.detail[:255],
        index=exc.index,
        start=start,
        actions=count,
    )
    if exc.counted:
        play.refusals += 1
        play.save(update_fields=["refusals", "updated_at"])
        if play.refusals >= conf.max_refusals() and session.status == GameSession.Status.ACTIVE:
            _close(
                session,
                GameSession.Closed.REFUSALS,
                GameSession.Status.ABANDONED,
                timezone.now(),
            )
    exc.refusals = play.refusals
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

    Raises
    ------
    SessionNotFound
        Not a session of ``player`` (nothing is counted).
    MoveRefused
        The submission does not replay; only the refusal was recorded.
    """
    refused: MoveRefused | None = None
    with transaction.atomic():
        session = (
            GameSession.objects.select_for_update(of=("self",))
            .filter(pk=session_id, player=player)
            .select_related("player")
            .first()
        )
        if session is None:
            raise SessionNotFound(session_id)
        play = session  # the verified state is on the session row itself
        now = now or timezone.now()
        try:
            with transaction.atomic():
                tail, state, results = _check(
                    session, play, seed=seed, start=start, actions=actions, digest=digest, now=now
                )
                if state is None:
                    return MovesOutcome(session=session, play=play, duplicate=True)
                return _apply(session, play, tail, state, results, now)
        except MoveRefused as exc:
            _refusal_record(session, play, exc, start, len(actions))
            refused = exc
    raise refused
