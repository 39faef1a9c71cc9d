"""Recording matches and aggregating them into labels (seed 001 §2.1).

:func:`match_record` records one match (the game records its verified batches with
:func:`matches_record`, below, which keeps the same rules). In one transaction it

1. locks the label row (``select_for_update``): every writer of a label's counts holds
   this lock, so concurrent matches are never lost or double-counted;
2. stores the :class:`~tilegame.models.Match` unless the same ``(game_session,
   dedupe_key)`` exists (then nothing changes: resubmission is idempotent);
3. bumps the attribute's :class:`~tilegame.models.LabelAttributeCount` with ``F()``;
4. recomputes the label from its matches with
   :func:`crowdplatform.quality.posterior.decide` (:func:`label_decide`): under the
   group's default ``aggregation = "weighted"`` each player's matches weigh by their
   skill (:class:`~crowdplatform.accounts.models.WorkerSkill` reliability, else the
   weight stored on the match), and acceptance needs ``min_matches`` **distinct
   players** and a posterior ``>= accept_confidence``; under ``"share"`` (seed 001's
   plain rule, kept to reproduce its experiment) the most common attribute is accepted
   once its share of the matches reaches ``accept_confidence`` with ``min_matches``
   matches (:func:`crowdplatform.quality.majority.acceptance`). A tie for first place is
   never accepted. ``attribute`` and ``confidence`` are the decision's winner and its
   posterior (share), ``matches`` the number of matches stored, and ``decision`` (JSON)
   the rule, the players counted, their weights and the posterior;
5. on acceptance sets ``accepted_at`` and creates the one ``label.accepted`` webhook
   delivery, sent by Celery after the commit, and the robot job of the request's
   ``on_accept_job`` (:func:`crowdplatform.labels.events.on_accepted`).

Trust (issue 10). ``LABELS_MAX_MATCHES_PER_PLAYER`` (default 1) caps the matches one
player may add to one label, whatever the number of sessions (``capped``); under the
weighted rule the cap holds separately for matches made on probation, so a player's one
counted match can still follow once they qualify. A player is
on **probation** until they have matched ``LABELS_PROBATION_HONEYPOTS`` (3) honeypots
with a reliability ``(right + 1) / (seen + 2) >= LABELS_PROBATION_RELIABILITY`` (0.7):
their matches are stored with weight 0 and never counted by the weighted rule (the
decision lists them as ``not_counted``), even after the player qualifies.

Matches are counted only while the label is an open request: for an accepted,
withdrawn or ground-truth label nothing is stored (reason ``closed``). A match to an
attribute outside the request's hints is not counted either (``not_permitted``).

Callers that record several matches in one transaction should call it in ascending
label id order, so that two transactions never wait on each other's locks (deadlock).

:func:`matches_record` records a whole batch (a verified submission of the game) with
the same rules and the same end state as one :func:`match_record` call per match, in
few statements: the labels' state is read once without a lock (a
:class:`LabelSnapshot`: counts, hints, thresholds, the matches with their players'
skill, the recording player's trust; :func:`label_snapshots`, or inside the caller's
own query through :func:`label_snapshot_sql`); each label that gets new
matches then has one ``UPDATE``, in ascending id order, which takes its row lock, adds
the matches and sets the decision and acceptance computed from the snapshot, but only
if the label still has the snapshot's number of matches (every writer of a label's
counts changes that number under the same lock). If the label was counted on in
between, it is read again under the lock and recomputed (two more statements); if it
was closed in between, nothing is counted. Then one ``INSERT`` stores the new matches
and one ``INSERT … ON CONFLICT DO UPDATE SET count = count + …`` adds them to the
per-attribute counts. Label rows are always locked before count rows, as here.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from decimal import Decimal
from typing import Any, Protocol

from django.conf import settings
from django.core.exceptions import ValidationError
from django.db import IntegrityError, connections, router, transaction
from django.db.models import F
from django.utils import timezone

from crowdplatform.accounts.models import WorkerSkill
from crowdplatform.labels.events import on_accepted
from crowdplatform.labels.models import (
    Attribute,
    AttributeGroup,
    Label,
    LabelAttributeCount,
    Match,
)
from crowdplatform.quality.majority import majority
from crowdplatform.quality.posterior import LabelDecision, PlayerSkill, decide

RECORDED = "recorded"
DUPLICATE = "duplicate"
CLOSED = "closed"
NOT_PERMITTED = "not_permitted"
CAPPED = "capped"


@dataclass(frozen=True)
class MatchOutcome:
    """What :func:`match_record` did.

    Attributes
    ----------
    recorded : bool
        A new match was stored and counted.
    reason : str
        ``recorded``, ``duplicate``, ``closed``, ``not_permitted`` or ``capped``.
    label : Label
        The label as it is after the call.
    match : Match or None
        The stored match (the existing one for a duplicate).
    accepted : bool
        This call accepted the label.
    """

    recorded: bool
    reason: str
    label: Label
    match: Match | None = None
    accepted: bool = False


def _cap() -> int | None:
    value = settings.LABELS_MAX_MATCHES_PER_PLAYER
    return int(value) if value else None


# --- trust and the decision ---------------------------------------------------------------


@dataclass(frozen=True)
class PlayerTrust:
    """What the acceptance path knows of the player who records matches.

    Attributes
    ----------
    honeypots_seen, honeypots_correct : int
        Honeypots the player matched, and matched right (the game's live counts, else
        the stored :class:`~crowdplatform.accounts.models.WorkerSkill`'s).
    reliability : float, optional
        The stored skill (``WorkerSkill.reliability``); None before the first refresh.
    """

    honeypots_seen: int = 0
    honeypots_correct: int = 0
    reliability: float | None = None

    @property
    def honeypot_reliability(self) -> float:
        return (self.honeypots_correct + 1) / (self.honeypots_seen + 2)

    @property
    def qualified(self) -> bool:
        """Past probation: enough honeypots, reliable enough on them."""
        need = int(settings.LABELS_PROBATION_HONEYPOTS)
        if need <= 0:
            return True
        return self.honeypots_seen >= need and self.honeypot_reliability >= float(
            settings.LABELS_PROBATION_RELIABILITY
        )

    @property
    def match_weight(self) -> float:
        """The weight stored on a new match: 0 on probation, else the reliability."""
        if not self.qualified:
            return 0.0
        return self.reliability if self.reliability is not None else self.honeypot_reliability


def _trust_parse(text: str | None) -> PlayerTrust:
    """``reliability:seen:correct`` as :func:`label_snapshot_sql` reads it (or nothing)."""
    if not text:
        return PlayerTrust()
    rel, seen, correct = text.split(":")
    return PlayerTrust(int(seen), int(correct), float(rel))


def player_trust(player_id: int, *, honeypots: tuple[int, int] | None = None) -> PlayerTrust:
    """The player's trust from their stored skill (one query); ``honeypots`` (seen,
    right) overrides the stored honeypot counts with the game's live ones."""
    skill = WorkerSkill.objects.filter(user_id=player_id).first()
    trust = (
        PlayerTrust(skill.honeypots_seen, skill.honeypots_correct, skill.reliability)
        if skill is not None
        else PlayerTrust()
    )
    return _with_honeypots(trust, honeypots)


def _with_honeypots(trust: PlayerTrust, honeypots: tuple[int, int] | None) -> PlayerTrust:
    if honeypots is None:
        return trust
    seen, correct = honeypots
    if seen < trust.honeypots_seen:  # the stored record counts more: keep the larger
        return trust
    return PlayerTrust(int(seen), int(correct), trust.reliability)


@dataclass(frozen=True)
class Vote:
    """One stored (or about to be stored) match as the decision sees it.

    ``weight`` is the match's stored weight (0: made on probation); ``skill`` the
    player's current stored reliability, which replaces it when known.
    """

    player_id: int
    attribute_id: int
    weight: float
    skill: float | None = None


def label_decide(
    *,
    aggregation: str,
    names: Mapping[int, str],
    hints: Iterable[int],
    min_matches: int,
    accept_confidence: Decimal,
    votes: Sequence[Vote],
) -> tuple[LabelDecision, dict[str, Any]]:
    """The label's decision from its matches, and the JSON stored as ``Label.decision``.

    ``"weighted"``: matches of weight 0 (probation) are left out; each other player
    counts with their stored skill, else the match's weight, in a one-coin model
    (:func:`crowdplatform.quality.posterior.decide`, rule ``posterior``); at most
    ``LABELS_MAX_MATCHES_PER_PLAYER`` matches of a player count. ``"share"``: every
    stored match counts (seed 001).
    """
    hint_ids = set(hints)
    class_ids = sorted(hint_ids) if hint_ids else sorted(names)
    classes = sorted(names[a] for a in class_ids)
    not_counted: list[dict[str, Any]] = []
    skills: dict[int, PlayerSkill] = {}
    if aggregation == AttributeGroup.Aggregation.SHARE:
        decision = decide(
            [(v.player_id, names[v.attribute_id]) for v in votes],
            classes,
            aggregation="share",
            min_matches=min_matches,
            accept_confidence=accept_confidence,
            per_player=None,
        )
    else:
        counted: list[tuple[int, str]] = []
        for v in votes:
            if v.weight <= 0:
                not_counted.append(
                    {"player": v.player_id, "attribute": names[v.attribute_id], "why": "probation"}
                )
                continue
            counted.append((v.player_id, names[v.attribute_id]))
            rel = v.skill if v.skill is not None else v.weight
            skills.setdefault(v.player_id, PlayerSkill(reliability=min(max(rel, 0.0), 1.0)))
        decision = decide(
            counted,
            classes,
            skills,
            aggregation="weighted",
            min_matches=min_matches,
            accept_confidence=accept_confidence,
            per_player=_cap(),
        )
    evidence = [
        {
            "player": e.player,
            "attribute": e.label,
            "weight": round(e.weight, 6) if math.isfinite(e.weight) else None,
            "reliability": (
                round(skills[e.player].reliability or 0.0, 6)
                if aggregation != AttributeGroup.Aggregation.SHARE
                else None
            ),
            "matches": e.matches,
        }
        for e in decision.evidence
    ]
    data = {
        "rule": decision.rule,
        "acceptance": decision.acceptance,
        "accepted": decision.accepted,
        "reason": decision.reason,
        "attribute": decision.label,
        "confidence": round(decision.confidence, 6),
        "players": decision.players,
        "matches": decision.matches,
        "min_matches": min_matches,
        "accept_confidence": str(accept_confidence),
        "posterior": {str(k): round(float(p), 6) for k, p in decision.posterior.items()},
        "evidence": evidence,
        "not_counted": not_counted,
    }
    return decision, data


def _winner_fields(
    decision: LabelDecision, names: Mapping[int, str], counts: Mapping[int, int]
) -> tuple[int | None, float]:
    """``attribute_id`` and ``confidence`` a label shows for a decision: its winner and
    posterior; without counted matches, the raw majority (confidence 0)."""
    ids = {name: a for a, name in names.items()}
    if decision.label is not None:
        return ids[str(decision.label)], float(decision.confidence)
    result = majority({names[a]: n for a, n in counts.items() if n})
    return (ids[result.winner] if result.winner is not None else None), 0.0


class SessionLike(Protocol):
    pk: int
    attribute_group_id: int
    player_id: int


@transaction.atomic
def match_record(
    *,
    label: Label | int,
    attribute: Attribute,
    player,
    game_session: SessionLike,
    dedupe_key: str,
    honeypots: tuple[int, int] | None = None,
) -> MatchOutcome:
    """Record that ``player``, in ``game_session``, matched ``label`` with ``attribute``.

    Parameters
    ----------
    label : Label or int
        The request (or its id).
    attribute : Attribute
        The common attribute of the chain's known tiles; must belong to the label's group.
    player : User
        The session's player.
    game_session : a game session (``pk``, ``attribute_group_id``, ``player_id``)
        The session the match was played in; its group must be the label's.
    dedupe_key : str
        Unique within the session (e.g. the index of the chain action in the proof);
        at most 64 characters.
    honeypots : (int, int), optional
        The player's live honeypot counts (seen, right), for probation; else the
        stored skill's.

    Raises
    ------
    ValidationError
        If the attribute, session or player does not fit the label (a bug in the caller
        or a forged request, never a player's mistake).
    """
    label_id = label.pk if isinstance(label, Label) else int(label)
    # FOR NO KEY UPDATE: the row is only counted on; inserts that reference it (tiles,
    # matches) take FOR KEY SHARE, which this lock does not block (no deadlock with them).
    locked = (
        Label.objects.select_for_update(of=("self",), no_key=True)
        .select_related("owner", "group")
        .get(pk=label_id)
    )
    key = str(dedupe_key)
    if not key or len(key) > 64:
        raise ValidationError({"dedupe_key": ["Give 1 to 64 characters."]})
    if attribute.group_id != locked.group_id:
        raise ValidationError({"attribute": ["The attribute is not of the label's group."]})
    if game_session.attribute_group_id != locked.group_id:
        raise ValidationError({"game_session": ["The session plays another attribute group."]})
    if game_session.player_id != player.pk:
        raise ValidationError({"player": ["The session belongs to another player."]})

    existing = Match.objects.filter(session_ref=game_session.pk, dedupe_key=key).first()
    if existing is not None:
        return MatchOutcome(False, DUPLICATE, locked, existing)
    if locked.status != Label.Status.REQUEST:
        return MatchOutcome(False, CLOSED, locked)
    hint_ids = set(locked.hints.values_list("pk", flat=True))
    if hint_ids and attribute.pk not in hint_ids:
        return MatchOutcome(False, NOT_PERMITTED, locked)
    cap = _cap()
    trust = player_trust(player.pk, honeypots=honeypots)
    if cap is not None:
        mine = Match.objects.filter(label=locked, player=player)
        weighing = mine.filter(weight__gt=0).count()
        used = _cap_used(
            locked.group.aggregation, trust.match_weight, weighing, mine.count() - weighing
        )
        if used >= cap:
            return MatchOutcome(False, CAPPED, locked)

    try:
        with transaction.atomic():
            match = Match.objects.create(
                label=locked,
                attribute=attribute,
                player=player,
                session_ref=game_session.pk,
                dedupe_key=key,
                weight=trust.match_weight,
            )
    except IntegrityError:  # the same key for another label, recorded concurrently
        existing = Match.objects.get(session_ref=game_session.pk, dedupe_key=key)
        return MatchOutcome(False, DUPLICATE, locked, existing)

    bumped = LabelAttributeCount.objects.filter(label=locked, attribute=attribute).update(
        count=F("count") + 1
    )
    if not bumped:
        LabelAttributeCount.objects.create(label=locked, attribute=attribute, count=1)
    counts: dict[int, int] = dict(
        LabelAttributeCount.objects.filter(label=locked).values_list("attribute_id", "count")
    )
    names = dict(Attribute.objects.filter(group_id=locked.group_id).values_list("pk", "name"))
    skill = dict(
        WorkerSkill.objects.filter(user__tile_matches__label=locked).values_list(
            "user_id", "reliability"
        )
    )
    votes = [
        Vote(p, a, w, skill.get(p))
        for p, a, w in Match.objects.filter(label=locked)
        .order_by("id")
        .values_list("player_id", "attribute_id", "weight")
    ]
    decision, data = label_decide(
        aggregation=locked.group.aggregation,
        names=names,
        hints=hint_ids,
        min_matches=locked.min_matches,
        accept_confidence=locked.accept_confidence,
        votes=votes,
    )
    locked.matches = sum(counts.values())
    locked.attribute_id, locked.confidence = _winner_fields(decision, names, counts)
    locked.decision = data
    fields = ["matches", "confidence", "attribute", "decision", "updated_at"]
    if decision.accepted:
        locked.status = Label.Status.ACCEPTED
        locked.accepted_at = timezone.now()
        fields += ["status", "accepted_at"]
    locked.save(update_fields=fields)
    if decision.accepted:
        on_accepted(label=locked)
    return MatchOutcome(True, RECORDED, locked, match, decision.accepted)


# --- batches -----------------------------------------------------------------------------


@dataclass(frozen=True)
class MatchClaim:
    """One match of a batch: ``label_id`` matched with ``attribute_id``, once per key."""

    label_id: int
    attribute_id: int
    dedupe_key: str


@dataclass
class LabelSnapshot:
    """What :func:`matches_record` needs to know of a label, read in one statement.

    Attributes
    ----------
    pk, group_id, status, matches, min_matches, accept_confidence
        The label's columns.
    counts : dict[int, int]
        Matches per attribute id (attributes without matches left out).
    names : dict[int, str]
        Name of every attribute of the label's group (tie-breaks, validation).
    hints : frozenset[int]
        The permitted attribute ids; empty means any attribute of the group.
    player_matches : int
        The player's matches of this label that weigh (read only when a per-player cap
        is set).
    player_probation : int
        The player's matches of this label made on probation (weight 0).
    aggregation : str
        The group's rule (``weighted`` or ``share``).
    votes : list of Vote
        The label's matches in the order they were made, with their players' skill.
    trust : PlayerTrust or None
        The recording player's stored trust (read when a player is given).
    """

    pk: int
    group_id: int
    status: str
    matches: int
    min_matches: int
    accept_confidence: Decimal
    counts: dict[int, int] = field(default_factory=dict)
    names: dict[int, str] = field(default_factory=dict)
    hints: frozenset[int] = frozenset()
    player_matches: int = 0
    player_probation: int = 0
    aggregation: str = AttributeGroup.Aggregation.WEIGHTED
    votes: list[Vote] = field(default_factory=list)
    trust: PlayerTrust | None = None


@dataclass(frozen=True)
class ClaimOutcome:
    """What happened to one claim: ``reason`` as in :class:`MatchOutcome`."""

    claim: MatchClaim
    reason: str

    @property
    def recorded(self) -> bool:
        return self.reason == RECORDED


@dataclass
class MatchesOutcome:
    """What :func:`matches_record` did: one outcome per claim, in the claims' order."""

    outcomes: list[ClaimOutcome] = field(default_factory=list)
    accepted: list[int] = field(default_factory=list)

    @property
    def recorded(self) -> int:
        return sum(1 for o in self.outcomes if o.recorded)


# The columns of a label snapshot, for the label table under alias {l}, its id as
# {label}; quoted names from the models' _meta. Per-label lists are comma-joined text
# from correlated sub-selects (an aggregate over no rows is NULL, read as empty).
_SNAPSHOT_SQL = {
    "snap_status": "{l}.status",
    "snap_group": "{l}.group_id",
    "snap_matches": "{l}.matches",
    "snap_min": "{l}.min_matches",
    "snap_accept": "{l}.accept_confidence",
    "snap_counts": (
        "(SELECT {join}(CAST(c.attribute_id AS TEXT) || ':' || CAST(c.{count} AS TEXT), ',')"
        " FROM {counts} c WHERE c.label_id = {label} AND c.{count} > 0)"
    ),
    "snap_names": (
        "(SELECT {join}(CAST(a.id AS TEXT) || ':' || a.name, ',')"
        " FROM {attributes} a WHERE a.group_id = {l}.group_id)"
    ),
    "snap_hints": (
        "(SELECT {join}(CAST(h.attribute_id AS TEXT), ',')"
        " FROM {hints} h WHERE h.label_id = {label})"
    ),
    "snap_aggregation": "(SELECT g.aggregation FROM {groups} g WHERE g.id = {l}.group_id)",
    # match id : player : attribute : stored weight : the player's skill (may be empty)
    "snap_votes": (
        "(SELECT {join}(CAST(m.id AS TEXT) || ':' || CAST(m.player_id AS TEXT) || ':'"
        " || CAST(m.attribute_id AS TEXT) || ':' || CAST(m.weight AS TEXT) || ':'"
        " || COALESCE(CAST(w.reliability AS TEXT), ''), ',')"
        " FROM {matches} m LEFT JOIN {skills} w ON w.user_id = m.player_id"
        " WHERE m.label_id = {label})"
    ),
}
# the player's matches of the label: weighing ones : made on probation
_PLAYER_SQL = (
    "(SELECT CAST(COUNT(CASE WHEN m.weight > 0 THEN 1 END) AS TEXT) || ':' ||"
    " CAST(COUNT(CASE WHEN m.weight <= 0 THEN 1 END) AS TEXT)"
    " FROM {matches} m WHERE m.label_id = {label} AND m.player_id = %s)"
)
_TRUST_SQL = (
    "(SELECT CAST(w.reliability AS TEXT) || ':' || CAST(w.honeypots_seen AS TEXT) || ':'"
    " || CAST(w.honeypots_correct AS TEXT) FROM {skills} w WHERE w.user_id = %s)"
)


def label_snapshot_sql(
    connection, alias: str, label_ref: str, *, player_id: int | None = None
) -> tuple[str, list[Any]]:
    """The select-list of a :class:`LabelSnapshot`, for the caller's own query.

    Parameters
    ----------
    connection : Django database connection
    alias : str
        The alias of the label table in the caller's ``FROM`` (e.g. ``l``).
    label_ref : str
        The SQL of the label's id there (e.g. ``t.label_id``).
    player_id : int, optional
        The player whose matches count against ``LABELS_MAX_MATCHES_PER_PLAYER``.

    Returns
    -------
    sql : str
        ``expr AS snap_…, …``; read the row back with :func:`label_snapshot_from`. No
        join multiplies rows.
    params : list
    """
    qn = connection.ops.quote_name
    names = {
        "l": alias,
        "label": label_ref,
        "counts": qn(LabelAttributeCount._meta.db_table),
        "attributes": qn(Attribute._meta.db_table),
        "hints": qn(Label.hints.through._meta.db_table),
        "matches": qn(Match._meta.db_table),
        "groups": qn(AttributeGroup._meta.db_table),
        "skills": qn(WorkerSkill._meta.db_table),
        "count": qn("count"),
        "join": "GROUP_CONCAT" if connection.vendor == "sqlite" else "STRING_AGG",
    }
    columns = [f"{sql.format(**names)} AS {key}" for key, sql in _SNAPSHOT_SQL.items()]
    params: list[Any] = []
    if _cap() is not None and player_id is not None:
        columns.append(f"{_PLAYER_SQL.format(**names)} AS snap_player")
        params.append(player_id)
    if player_id is not None:
        columns.append(f"{_TRUST_SQL.format(**names)} AS snap_trust")
        params.append(player_id)
    return ", ".join(columns), params


def _split(text: str | None) -> Iterable[list[str]]:
    return (item.split(":", 1) for item in (text or "").split(",") if item)


def label_snapshot_from(row: Mapping[str, Any], pk: int) -> LabelSnapshot:
    """The snapshot of label ``pk`` from a row read with :func:`label_snapshot_sql`."""
    accept = row["snap_accept"]
    return LabelSnapshot(
        pk=pk,
        group_id=row["snap_group"],
        status=row["snap_status"],
        matches=row["snap_matches"],
        min_matches=row["snap_min"],
        # exact: SQLite hands a decimal back as a float, whose repr is the decimal
        accept_confidence=accept if isinstance(accept, Decimal) else Decimal(repr(accept)),
        counts={int(a): int(n) for a, n in _split(row["snap_counts"])},
        names={int(a): name for a, name in _split(row["snap_names"])},
        hints=frozenset(int(h) for h in (row["snap_hints"] or "").split(",") if h),
        player_matches=int((row.get("snap_player") or "0:0").split(":")[0]),
        player_probation=int((row.get("snap_player") or "0:0").split(":")[1]),
        aggregation=row["snap_aggregation"] or AttributeGroup.Aggregation.WEIGHTED,
        votes=_votes_parse(row["snap_votes"]),
        trust=_trust_parse(row["snap_trust"]) if "snap_trust" in row else None,
    )


def _votes_parse(text: str | None) -> list[Vote]:
    rows = []
    for item in (text or "").split(","):
        if item:
            mid, player, attribute, weight, skill = item.split(":")
            vote = Vote(int(player), int(attribute), float(weight), float(skill) if skill else None)
            rows.append((int(mid), vote))
    rows.sort(key=lambda r: r[0])  # the order the matches were made
    return [v for _, v in rows]


def label_snapshots(label_ids: Iterable[int], *, player_id: int | None = None) -> dict:
    """Snapshots of the given labels in one query (``{id: LabelSnapshot}``)."""
    ids = sorted({int(pk) for pk in label_ids})
    if not ids:
        return {}
    connection = connections[router.db_for_read(Label)]
    columns, params = label_snapshot_sql(connection, "l", "l.id", player_id=player_id)
    table = connection.ops.quote_name(Label._meta.db_table)
    marks = ", ".join(["%s"] * len(ids))
    query = f"SELECT l.id, {columns} FROM {table} l WHERE l.id IN ({marks})"  # noqa: S608
    with connection.cursor() as cursor:
        cursor.execute(query, [*params, *ids])
        names = [c[0] for c in cursor.description]
        rows = [dict(zip(names, r, strict=True)) for r in cursor.fetchall()]
    return {row["id"]: label_snapshot_from(row, row["id"]) for row in rows}


@dataclass
class _Plan:
    reasons: list[str]
    counts: dict[int, int]
    accepted: bool = False
    winner: int | None = None
    confidence: float = 0.0
    decision: dict[str, Any] = field(default_factory=dict)
    weight: float = 0.0

    @property
    def recorded(self) -> int:
        return self.reasons.count(RECORDED)


def _plan(
    snap: LabelSnapshot,
    claims: Sequence[MatchClaim],
    cap: int | None,
    player_id: int,
    trust: PlayerTrust,
) -> _Plan:
    """Decide each claim in order, as :func:`match_record` would one after the other."""
    for claim in claims:
        if claim.attribute_id not in snap.names:
            raise ValidationError({"attribute": ["The attribute is not of the label's group."]})
    counts = dict(snap.counts)
    plan = _Plan(reasons=[], counts=counts, weight=trust.match_weight)
    if snap.status != Label.Status.REQUEST:
        plan.reasons = [CLOSED] * len(claims)
        return plan
    mine = _cap_used(snap.aggregation, plan.weight, snap.player_matches, snap.player_probation)
    votes = list(snap.votes)
    decision = None
    for claim in claims:
        if plan.accepted:
            plan.reasons.append(CLOSED)
        elif snap.hints and claim.attribute_id not in snap.hints:
            plan.reasons.append(NOT_PERMITTED)
        elif cap is not None and mine >= cap:
            plan.reasons.append(CAPPED)
        else:
            plan.reasons.append(RECORDED)
            counts[claim.attribute_id] = counts.get(claim.attribute_id, 0) + 1
            mine += 1
            votes.append(Vote(player_id, claim.attribute_id, plan.weight, trust.reliability))
            decision, plan.decision = label_decide(
                aggregation=snap.aggregation,
                names=snap.names,
                hints=snap.hints,
                min_matches=snap.min_matches,
                accept_confidence=snap.accept_confidence,
                votes=votes,
            )
            plan.accepted = decision.accepted
    if decision is not None:
        plan.winner, plan.confidence = _winner_fields(decision, snap.names, counts)
    return plan


def _cap_used(aggregation: str, weight: float, weighing: int, probation: int) -> int:
    """The player's matches of a label that count against ``LABELS_MAX_MATCHES_PER_PLAYER``:
    under the weighted rule the cap holds separately for matches that weigh and matches
    made on probation (a player who qualifies later still adds their counted one); under
    the share rule every match counts against it."""
    if aggregation == AttributeGroup.Aggregation.SHARE:
        return weighing + probation
    return weighing if weight > 0 else probation


def _label_fields(plan: _Plan, now: datetime) -> dict[str, Any]:
    fields: dict[str, Any] = {
        "matches": sum(plan.counts.values()),
        "confidence": plan.confidence,
        "attribute_id": plan.winner,
        "decision": plan.decision,
        "updated_at": now,
    }
    if plan.accepted:
        fields.update(status=Label.Status.ACCEPTED, accepted_at=now)
    return fields


_LABEL_SQL = "UPDATE {table} SET {sets} WHERE id = %s AND status = %s RETURNING matches"


def _label_write(
    snap: LabelSnapshot,
    plan: _Plan,
    claims: Sequence[MatchClaim],
    cap: int | None,
    player_id: int,
    trust: PlayerTrust,
    now: datetime,
) -> tuple[LabelSnapshot, _Plan]:
    """Write a label's new matches; return the snapshot and plan that were applied.

    One ``UPDATE`` takes the label's row lock, adds the matches and, if the label still
    has the snapshot's number of matches (nothing was counted on it since), sets the
    plan's majority and acceptance. If the label was closed meanwhile nothing is written
    and every claim is ``closed``. If it was counted on, it is read again under the lock
    and recomputed (two more statements).
    """
    connection = connections[router.db_for_write(Label)]
    meta = Label._meta
    at = meta.get_field("updated_at").get_db_prep_save(now, connection)
    sets = ["matches = matches + %s"]
    params: list[Any] = [plan.recorded]
    decision = meta.get_field("decision").get_db_prep_save(plan.decision, connection)
    fresh = {"confidence": plan.confidence, "attribute_id": plan.winner, "decision": decision}
    if plan.accepted:
        fresh.update(status=Label.Status.ACCEPTED, accepted_at=at)
    for column, value in fresh.items():  # only if nothing was counted since the snapshot
        sets.append(f"{column} = CASE WHEN matches = %s THEN %s ELSE {column} END")
        params += [snap.matches, value]
    sets.append("updated_at = %s")
    params += [at, snap.pk, Label.Status.REQUEST]
    query = _LABEL_SQL.format(  # noqa: S608 (a quoted table name; values as parameters)
        table=connection.ops.quote_name(meta.db_table), sets=", ".join(sets)
    )
    with connection.cursor() as cursor:
        cursor.execute(query, params)
        row = cursor.fetchone()
    if row is None:  # accepted or withdrawn since the snapshot: closed, nothing counted
        return snap, _Plan(reasons=[CLOSED] * len(claims), counts=snap.counts)
    if row[0] - plan.recorded == snap.matches:
        return snap, plan
    # counted on since the snapshot: the row is locked now, so this read is current
    # (its counts do not hold this batch yet; its matches do)
    snap = label_snapshots([snap.pk], player_id=player_id)[snap.pk]
    snap.matches = sum(snap.counts.values())
    plan = _plan(snap, claims, cap, player_id, trust)
    Label.objects.filter(pk=snap.pk).update(**_label_fields(plan, now))
    return snap, plan


def _matches_insert(matches: Sequence[Match], now: datetime) -> None:
    """Insert the new matches in one statement (a reused key raises IntegrityError)."""
    connection = connections[router.db_for_write(Match)]
    meta = Match._meta
    names = ["label", "attribute", "player", "session_ref", "dedupe_key", "weight", "created_at"]
    fields = [meta.get_field(n) for n in names]
    at = meta.get_field("created_at").get_db_prep_save(now, connection)
    params: list[Any] = []
    for m in matches:
        params += [m.label_id, m.attribute_id, m.player_id, m.session_ref, m.dedupe_key]
        params += [m.weight, at]
    qn = connection.ops.quote_name
    row = "(" + ", ".join(["%s"] * len(fields)) + ")"
    query = "INSERT INTO {} ({}) VALUES {}".format(  # noqa: S608 (quoted names; parameters)
        qn(meta.db_table), ", ".join(qn(f.column) for f in fields), ", ".join([row] * len(matches))
    )
    with connection.cursor() as cursor:
        cursor.execute(query, params)


def _counts_add(bumps: Mapping[tuple[int, int], int]) -> None:
    """Add ``n`` to the count of each ``(label, attribute)`` in one upsert statement."""
    meta = LabelAttributeCount._meta
    db = router.db_for_write(LabelAttributeCount)
    qn = connections[db].ops.quote_name
    table = qn(meta.db_table)
    label, attribute, count = (
        qn(meta.get_field(f).column) for f in ("label", "attribute", "count")
    )
    rows = sorted(bumps.items())  # one order for every writer: no deadlock between upserts
    values = ", ".join(["(%s, %s, %s)"] * len(rows))
    params = [p for (label_id, attribute_id), n in rows for p in (label_id, attribute_id, n)]
    # quoted names from the model's _meta; every value is a parameter
    conflict = f"ON CONFLICT ({label}, {attribute}) DO UPDATE SET {count} = {table}.{count}"
    sql = f"INSERT INTO {table} ({label}, {attribute}, {count}) VALUES {values} "  # noqa: S608
    sql += f"{conflict} + EXCLUDED.{count}"
    with connections[db].cursor() as cursor:
        cursor.execute(sql, params)


def _snapshot_trust(
    snapshots: Mapping[int, LabelSnapshot], player_id: int, honeypots: tuple[int, int] | None
) -> PlayerTrust:
    """The recording player's trust: from the snapshots (read with the player), else
    one query."""
    for snap in snapshots.values():
        if snap.trust is not None:
            return _with_honeypots(snap.trust, honeypots)
    return player_trust(player_id, honeypots=honeypots)


def matches_preview(
    claims: Sequence[MatchClaim],
    snapshots: Mapping[int, LabelSnapshot],
    *,
    player_id: int,
    honeypots: tuple[int, int] | None = None,
) -> int:
    """How many of ``claims`` :func:`matches_record` will record if the snapshots are
    current and the keys new (no query when the snapshots were read with the player; a
    caller that must write the number before the labels are locked corrects it
    afterwards in the rare case they were not)."""
    cap = _cap()
    by_label: dict[int, list[MatchClaim]] = {}
    for claim in claims:
        by_label.setdefault(int(claim.label_id), []).append(claim)
    trust = _snapshot_trust(snapshots, player_id, honeypots)
    total = 0
    for label_id, mine in by_label.items():
        snap = snapshots.get(label_id)
        if snap is not None:
            total += _plan(snap, mine, cap, player_id, trust).recorded
    return total


def matches_record(
    *,
    player,
    game_session: SessionLike,
    claims: Sequence[MatchClaim],
    snapshots: Mapping[int, LabelSnapshot] | None = None,
    keys_are_new: bool = False,
    now: datetime | None = None,
    honeypots: tuple[int, int] | None = None,
) -> MatchesOutcome:
    """Record a batch of matches with :func:`match_record`'s semantics, in few statements.

    Parameters
    ----------
    player : User
        The session's player.
    game_session : a game session (``pk``, ``attribute_group_id``, ``player_id``)
        The session every claim was played in; its group must be each label's.
    claims : sequence of MatchClaim
        The matches, in the order they were played (a per-player cap and an acceptance
        take effect from the claim that reaches them on).
    snapshots : mapping of label id to LabelSnapshot, optional
        The labels as the caller read them (:func:`label_snapshot_sql` in its own
        query, without locks); read here in one query when left out. A stale
        snapshot is detected and that label is re-read under its lock.
    keys_are_new : bool, default False
        The caller guarantees that no claim's key was recorded for the session before
        and that no other transaction records for this session meanwhile (the game:
        keys of the actions past the verified ones, under the session's row lock).
        Otherwise one query looks the keys up first; a resubmitted key is a
        ``duplicate`` and changes nothing.
    now : datetime, optional
    honeypots : (int, int), optional
        The player's live honeypot counts (seen, right), for probation (the game's);
        else the stored skill's.

    Returns
    -------
    MatchesOutcome

    Raises
    ------
    ValidationError
        An attribute, the session or the player does not fit a label (nothing written).

    Notes
    -----
    Statements: the snapshot read (unless given), the duplicate look-up (unless
    ``keys_are_new``), one conditional ``UPDATE`` per label that gets a new match, one
    ``INSERT`` of the matches and one upsert of the counts. Labels are locked by their
    ``UPDATE``, in ascending id order, before any count row (the order of
    :func:`match_record`); an ``label.accepted`` delivery is created once per accepted
    label, after its counts are written.
    """
    now = now or timezone.now()
    cap = _cap()
    if game_session.player_id != player.pk:
        raise ValidationError({"player": ["The session belongs to another player."]})
    seen: set[str] = set()
    duplicate_claims: set[int] = set()
    for i, claim in enumerate(claims):
        if not claim.dedupe_key or len(claim.dedupe_key) > 64:
            raise ValidationError({"dedupe_key": ["Give 1 to 64 characters."]})
        if claim.dedupe_key in seen:
            duplicate_claims.add(i)
        seen.add(claim.dedupe_key)
    outcome = MatchesOutcome()
    if not claims:
        return outcome
    if not keys_are_new:
        recorded_before = set(
            Match.objects.filter(session_ref=game_session.pk, dedupe_key__in=seen).values_list(
                "dedupe_key", flat=True
            )
        )
        duplicate_claims |= {i for i, c in enumerate(claims) if c.dedupe_key in recorded_before}
    by_label: dict[int, list[int]] = {}
    for i, claim in enumerate(claims):
        if i not in duplicate_claims:
            by_label.setdefault(int(claim.label_id), []).append(i)
    snaps = dict(snapshots or {})
    missing = [pk for pk in by_label if pk not in snaps]
    if missing:
        snaps.update(label_snapshots(missing, player_id=player.pk))
    trust = _snapshot_trust(snaps, player.pk, honeypots)
    plans: dict[int, _Plan] = {}
    for label_id, indices in by_label.items():  # every check before the first write
        snap = snaps.get(label_id)
        if snap is None:
            raise Label.DoesNotExist(f"No label {label_id}.")
        if snap.group_id != game_session.attribute_group_id:
            raise ValidationError({"game_session": ["The session plays another attribute group."]})
        plans[label_id] = _plan(snap, [claims[i] for i in indices], cap, player.pk, trust)
    reasons = [DUPLICATE] * len(claims)
    new: list[Match] = []
    bumps: dict[tuple[int, int], int] = {}
    with transaction.atomic(savepoint=False):
        for label_id in sorted(by_label):  # lock order: ascending label ids
            snap, plan = snaps[label_id], plans[label_id]
            mine = [claims[i] for i in by_label[label_id]]
            if plan.recorded:
                snap, plan = _label_write(snap, plan, mine, cap, player.pk, trust, now)
            for i, reason in zip(by_label[label_id], plan.reasons, strict=True):
                reasons[i] = reason
                if reason == RECORDED:
                    claim = claims[i]
                    new.append(
                        Match(
                            label_id=label_id,
                            attribute_id=claim.attribute_id,
                            player_id=player.pk,
                            session_ref=game_session.pk,
                            dedupe_key=claim.dedupe_key,
                            weight=plan.weight,
                            created_at=now,
                        )
                    )
                    key = (label_id, claim.attribute_id)
                    bumps[key] = bumps.get(key, 0) + 1
            if plan.accepted:
                outcome.accepted.append(label_id)
        if new:
            _matches_insert(new, now)
            _counts_add(bumps)
        for label_id in outcome.accepted:
            label = Label.objects.select_related("owner", "group", "attribute").get(pk=label_id)
            on_accepted(label=label)
    outcome.outcomes = [ClaimOutcome(c, r) for c, r in zip(claims, reasons, strict=True)]
    return outcome
