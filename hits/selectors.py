"""Reads with rules: what a worker may see and do next, progress, earnings, ownership.

Which HIT comes next (:func:`hit_next_for`)
    Gold HITs are mixed into each worker's sequence of a campaign: the worker's *position*
    is the number of HITs of the campaign they hold or did (accepted, submitted, approved,
    rejected -- a returned or expired one does not count, so returning a gold HIT does not
    skip it). Position ``p`` is scheduled gold when it is the one position drawn uniformly
    among the first :data:`FIRST_GOLD_WITHIN` (5), or when a uniform draw ``u_p <
    gold_share``; the draws come from a generator seeded by an HMAC (``SECRET_KEY``) of
    the campaign and the worker, so the schedule is stable (a preview shows what an accept
    gives) and unpredictable. A gold HIT is *due* when the worker has fewer gold HITs than
    scheduled up to their position; then an open gold HIT is served, else the oldest plain
    one (or a gold one when no plain HIT is left). Which gold HIT: each worker meets the
    campaign's gold HITs in their own order, by the key ``pk · a_w mod (2^31 - 1)`` with a
    multiplier ``a_w`` drawn per worker (a permutation of the ids, computed in SQL).
"""

from __future__ import annotations

import hashlib
import hmac
from dataclasses import dataclass
from decimal import Decimal
from typing import Any

import numpy as np
from django.conf import settings
from django.db.models import (
    BigIntegerField,
    Count,
    Exists,
    F,
    IntegerField,
    Min,
    OuterRef,
    Q,
    QuerySet,
    Subquery,
    Sum,
    Value,
)
from django.db.models.functions import Coalesce
from django.utils import timezone
from django.utils.html import format_html
from django.utils.safestring import SafeString

from crowdplatform.quality.spam import answer_digest, canonical_answer, duplicate_submissions

from .kinds import KindValidationError, get_kind
from .models import (
    HIT,
    LIVE_STATUSES,
    Assignment,
    Campaign,
    GoldResult,
    LedgerEntry,
    QualificationType,
    SupervisorGrant,
    WorkerBlock,
)
from .qualifications import WorkerRecord, describe, unmet_requirements, worker_record

S = Assignment.Status


def _not_blocking(worker: Any) -> Q:
    """Campaigns whose owner has not blocked this worker (none if blocked platform-wide)."""
    blocks = WorkerBlock.objects.filter(worker=worker)
    by_user = blocks.filter(requester_user=OuterRef("owner_user"))
    by_client = blocks.filter(requester_client=OuterRef("owner_client"))
    platform = blocks.filter(requester_user__isnull=True, requester_client__isnull=True)
    return ~Q(Exists(by_user)) & ~Q(Exists(by_client)) & ~Q(Exists(platform))


def campaigns_open(*, now=None) -> QuerySet[Campaign]:
    now = now or timezone.now()
    return Campaign.objects.filter(status=Campaign.Status.PUBLISHED).filter(
        Q(expires_at__isnull=True) | Q(expires_at__gt=now)
    )


def _live_count(statuses: tuple[str, ...]) -> Subquery:
    return Subquery(
        Assignment.objects.filter(hit=OuterRef("pk"), status__in=statuses)
        .order_by()
        .values("hit")
        .annotate(n=Count("pk"))
        .values("n"),
        output_field=IntegerField(),
    )


def hits_open_for(*, worker: Any, campaigns: QuerySet[Campaign] | None = None) -> QuerySet[HIT]:
    """HITs of open campaigns with a free slot that this worker has never touched.

    Qualification requirements and blocks are checked separately (campaign level).
    """
    campaigns = campaigns if campaigns is not None else campaigns_open()
    mine = Assignment.objects.filter(hit=OuterRef("pk"), worker=worker)
    live_all = _live_count(LIVE_STATUSES)
    live_not_rejected = _live_count(tuple(s for s in LIVE_STATUSES if s != S.REJECTED))
    slots = F("campaign__assignments_per_hit") + F("extra_assignments")
    return (
        HIT.objects.filter(campaign__in=campaigns)
        .annotate(
            live=Coalesce(live_all, 0), live_nr=Coalesce(live_not_rejected, 0), mine=Exists(mine)
        )
        .filter(mine=False)
        .filter(
            Q(is_gold=True)
            | Q(campaign__republish_rejected=False, live__lt=slots)
            | Q(campaign__republish_rejected=True, live_nr__lt=slots)
        )
    )


# --------------------------------------------------------------------------- gold schedule

#: Every worker meets a gold HIT among their first this many HITs of a campaign.
FIRST_GOLD_WITHIN = 5
#: The prime modulus of the per-worker gold order (ids must stay below it).
GOLD_ORDER_PRIME = 2**31 - 1
_GOLD_ORDER_ROOT = 48271  # a primitive root modulo GOLD_ORDER_PRIME


def _keyed(*parts: object) -> int:
    message = ":".join(str(p) for p in ("hits.gold", *parts)).encode()
    digest = hmac.new(settings.SECRET_KEY.encode(), message, hashlib.sha256).digest()
    return int.from_bytes(digest[:16], "big")


def gold_schedule(n: int, *, share: float, seed: int) -> np.ndarray:
    """Which of positions ``0 .. n-1`` are gold (bool array of shape (n,)).

    One position drawn uniformly among the first :data:`FIRST_GOLD_WITHIN`, and every
    position with probability ``share``. A longer schedule extends a shorter one with the
    same seed (the draws are taken in order), so a worker's past positions never change.
    """
    rng = np.random.default_rng(seed)
    first = int(rng.integers(FIRST_GOLD_WITHIN))
    out = rng.random(n) < share
    if first < n:
        out[first] = True
    return out


def gold_seed(campaign_id: int, worker_id: int) -> int:
    """The seed of this worker's gold schedule in this campaign (secret-keyed)."""
    return _keyed("schedule", campaign_id, worker_id)


def gold_due(*, campaign: Campaign, worker_id: int, position: int, gold_taken: int) -> bool:
    """Whether the HIT at ``position`` (0-based) should be gold for this worker: fewer gold
    HITs taken than scheduled up to and including it."""
    schedule = gold_schedule(
        position + 1,
        share=float(campaign.gold_share),
        seed=gold_seed(campaign.pk, worker_id),
    )
    return gold_taken < int(schedule.sum())


def _gold_multiplier(worker_id: int) -> int:
    return pow(
        _GOLD_ORDER_ROOT, 1 + _keyed("order", worker_id) % (GOLD_ORDER_PRIME - 2), GOLD_ORDER_PRIME
    )


def _gold_key(worker_id: int):
    """SQL expression of a HIT's rank in this worker's gold order."""
    a = Value(_gold_multiplier(worker_id), output_field=BigIntegerField())
    return (F("pk") * a) % Value(GOLD_ORDER_PRIME, output_field=BigIntegerField())


def _gold_pk(worker_id: int, key: int) -> int:
    """The HIT id whose gold key is ``key`` (the inverse of :func:`_gold_key`)."""
    inverse = pow(_gold_multiplier(worker_id), -1, GOLD_ORDER_PRIME)
    return key * inverse % GOLD_ORDER_PRIME


def _positions(worker: Any, campaign_ids: list[int]) -> dict[int, tuple[int, int]]:
    """Per campaign: (HITs the worker holds or did, of which gold) -- one query."""
    rows = (
        Assignment.objects.filter(
            worker=worker, hit__campaign_id__in=campaign_ids, status__in=LIVE_STATUSES
        )
        .order_by()
        .values("hit__campaign_id")
        .annotate(n=Count("pk"), gold=Count("pk", filter=Q(hit__is_gold=True)))
        .values_list("hit__campaign_id", "n", "gold")
    )
    return {campaign: (n, gold) for campaign, n, gold in rows}


def _worker_id(worker: Any) -> int:
    return worker if isinstance(worker, int) else worker.pk


@dataclass
class CampaignOffer:
    """One row of the worker's HIT list."""

    campaign: Campaign
    available: int
    requester: str
    #: The HIT the Preview button shows: the one :func:`hit_next_for` would give.
    preview_hit_id: int | None = None


def requester_name(campaign: Campaign) -> str:
    if campaign.owner_client_id:
        return f"robot {campaign.owner_client.name}"
    owner = campaign.owner_user
    profile = getattr(owner, "profile", None)
    return (profile.display_name if profile and profile.display_name else None) or str(owner)


def campaigns_available_for(*, worker: Any) -> list[CampaignOffer]:
    """Open campaigns the worker may work on, with the number of HITs left for them.

    Blocked workers do not see the blocking requester's campaigns; workers who do not
    meet a campaign's qualification requirements do not see it either.
    """
    record = worker_record(worker=worker)
    campaigns = (
        campaigns_open()
        .filter(_not_blocking(worker))
        .select_related("owner_user__profile", "owner_client")
        .prefetch_related("requirements__qualification_type")
    )
    eligible = [c for c in campaigns if not unmet_requirements(campaign=c, record=record)]
    if not eligible:
        return []
    ids = [c.pk for c in eligible]
    rows = (
        hits_open_for(worker=worker, campaigns=Campaign.objects.filter(pk__in=ids))
        .annotate(gold_key=_gold_key(_worker_id(worker)))
        .order_by()
        .values("campaign")
        .annotate(
            n=Count("pk"),
            first_plain=Min("pk", filter=Q(is_gold=False)),
            first_gold=Min("gold_key", filter=Q(is_gold=True)),
        )
        .values_list("campaign", "n", "first_plain", "first_gold")
    )
    # two queries for every campaign's count and preview HIT (hit_next_for's choice)
    positions = _positions(worker, ids)
    by_pk = {c.pk: c for c in eligible}
    open_hits = {}
    for campaign_id, n, plain, gold_key in rows:
        gold = _gold_pk(_worker_id(worker), gold_key) if gold_key is not None else None
        position, gold_taken = positions.get(campaign_id, (0, 0))
        due = gold is not None and gold_due(
            campaign=by_pk[campaign_id],
            worker_id=_worker_id(worker),
            position=position,
            gold_taken=gold_taken,
        )
        open_hits[campaign_id] = (n, gold if due or plain is None else plain)
    return [
        CampaignOffer(
            campaign=c,
            available=open_hits[c.pk][0],
            requester=requester_name(c),
            preview_hit_id=open_hits[c.pk][1],
        )
        for c in eligible
        if c.pk in open_hits
    ]


def campaigns_locked_for(
    *, worker: Any
) -> list[tuple[Campaign, list[str], list[QualificationType]]]:
    """Open campaigns hidden from the worker only by qualification requirements, with what is
    missing and which tests would unlock them (so the list can point to the tests)."""
    record: WorkerRecord = worker_record(worker=worker)
    out = []
    campaigns = (
        campaigns_open()
        .filter(_not_blocking(worker))
        .prefetch_related("requirements__qualification_type")
    )
    for campaign in campaigns:
        unmet = unmet_requirements(campaign=campaign, record=record)
        if unmet:
            tests = [
                r.qualification_type
                for r in unmet
                if r.qualification_type is not None and r.qualification_type.is_active
            ]
            out.append((campaign, [describe(r) for r in unmet], tests))
    return out


def hit_next_for(*, worker: Any, campaign: Campaign) -> HIT | None:
    """The next HIT of this campaign the worker may accept, or None: a gold HIT when one
    is due by the worker's gold schedule (module doc), else the oldest plain HIT, else a
    gold one."""
    worker_id = _worker_id(worker)
    open_hits = hits_open_for(worker=worker, campaigns=Campaign.objects.filter(pk=campaign.pk))
    gold = open_hits.filter(is_gold=True).annotate(k=_gold_key(worker_id)).order_by("k").first()
    if gold is not None:
        position, gold_taken = _positions(worker, [campaign.pk]).get(campaign.pk, (0, 0))
        if gold_due(
            campaign=campaign, worker_id=worker_id, position=position, gold_taken=gold_taken
        ):
            return gold
    return open_hits.filter(is_gold=False).order_by("id").first() or gold


def assignment_active_of(*, worker: Any, hit: HIT) -> Assignment | None:
    return Assignment.objects.filter(worker=worker, hit=hit, status=S.ACCEPTED).first()


def assignments_of_worker(*, worker: Any) -> QuerySet[Assignment]:
    return Assignment.objects.filter(worker=worker).select_related("hit__campaign")


@dataclass(frozen=True)
class Earnings:
    rewards: Decimal
    bonuses: Decimal
    #: Rewards and bonuses taken back from a declared spammer (<= 0).
    reversals: Decimal = Decimal("0.00")

    @property
    def total(self) -> Decimal:
        return self.rewards + self.bonuses + self.reversals


def earnings_of(*, worker: Any) -> Earnings:
    sums = LedgerEntry.objects.filter(worker=worker).aggregate(
        rewards=Sum("amount", filter=Q(kind=LedgerEntry.Kind.REWARD)),
        bonuses=Sum("amount", filter=Q(kind=LedgerEntry.Kind.BONUS)),
        reversals=Sum("amount", filter=Q(kind=LedgerEntry.Kind.REVERSAL)),
    )
    cent = Decimal("0.01")
    return Earnings(
        rewards=Decimal(sums["rewards"] or 0).quantize(cent),
        bonuses=Decimal(sums["bonuses"] or 0).quantize(cent),
        reversals=Decimal(sums["reversals"] or 0).quantize(cent),
    )


def earnings_by_assignment(*, worker: Any) -> dict[int, Decimal]:
    rows = (
        LedgerEntry.objects.filter(worker=worker)
        .order_by()
        .values("assignment")
        .annotate(total=Sum("amount"))
        .values_list("assignment", "total")
    )
    return {pk: Decimal(total).quantize(Decimal("0.01")) for pk, total in rows}


def campaigns_with_progress(queryset: QuerySet[Campaign]) -> QuerySet[Campaign]:
    """Annotate ``n_hits`` (non-gold), ``n_extra`` (slots added by dynamic overlap),
    ``n_approved``, ``n_submitted``, ``n_accepted``, ``n_rejected`` (assignments on
    non-gold HITs)."""
    regular = Q(hits__is_gold=False)

    def count(status: str) -> Count:
        return Count("hits__assignments", filter=regular & Q(hits__assignments__status=status))

    extra = Subquery(
        HIT.objects.filter(campaign=OuterRef("pk"), is_gold=False)
        .order_by()
        .values("campaign")
        .annotate(s=Sum("extra_assignments"))
        .values("s"),
        output_field=IntegerField(),
    )
    return queryset.annotate(
        n_extra=Coalesce(extra, 0),
        n_hits=Count("hits", filter=regular, distinct=True),
        n_gold=Count("hits", filter=Q(hits__is_gold=True), distinct=True),
        n_approved=count(S.APPROVED),
        n_submitted=count(S.SUBMITTED),
        n_accepted=count(S.ACCEPTED),
        n_rejected=count(S.REJECTED),
    )


def progress_of(campaign: Campaign) -> dict[str, int]:
    """Progress of an annotated campaign (see :func:`campaigns_with_progress`)."""
    if not hasattr(campaign, "n_hits"):
        campaign = campaigns_with_progress(Campaign.objects.filter(pk=campaign.pk)).get()
    needed = campaign.n_hits * campaign.assignments_per_hit + campaign.n_extra
    return {
        "hits": campaign.n_hits,
        "needed": needed,
        "approved": campaign.n_approved,
        "submitted": campaign.n_submitted,
        "accepted": campaign.n_accepted,
        "rejected": campaign.n_rejected,
        "percent_done": round(100 * campaign.n_approved / needed) if needed else 0,
    }


@dataclass(frozen=True)
class GoldFeedback:
    """What a worker is told right after a gold HIT in a training phase."""

    correct: bool
    #: The expected answer drawn by the kind (safe HTML).
    expected_html: SafeString


def gold_feedback_for(*, assignment: Assignment) -> GoldFeedback | None:
    """The feedback on a scored gold assignment of a campaign with ``gold_feedback``;
    None otherwise (no campaign tells which HITs were gold unless it says so)."""
    hit = assignment.hit
    campaign = hit.campaign
    if not (hit.is_gold and campaign.gold_feedback):
        return None
    result = GoldResult.objects.filter(assignment_id=assignment.pk).first()
    if result is None:
        return None
    try:
        html = get_kind(campaign.kind).render_answer(hit.gold_answer, hit.payload)
    except (KeyError, TypeError, ValueError):
        html = format_html("<code>{}</code>", canonical_answer(hit.gold_answer))
    return GoldFeedback(correct=result.correct, expected_html=SafeString(html))


#: Statuses of assignments whose answers the duplicate check compares.
ANSWERED = (S.SUBMITTED, S.APPROVED, S.REJECTED)


def duplicate_answers(*, campaign_ids: list[int]) -> dict[int, frozenset[int]]:
    """Identical answers from different accounts, for the review screen.

    Only campaigns of kinds with free-form answers (``free_form_answers = True``: build
    grids, outlines) are checked -- on categorical or rating answers honest workers agree
    exactly all the time. Gold HITs are left out (the right answer is the same for all).
    Within each campaign, across its HITs, answers are compared canonically
    (:func:`crowdplatform.quality.spam.duplicate_submissions`).

    Returns
    -------
    dict
        assignment id -> the *other* workers who submitted exactly the same answer (only
        assignments that have such copies).
    """
    free_form = [
        c.pk
        for c in Campaign.objects.filter(pk__in=campaign_ids).only("pk", "kind")
        if getattr(_kind_or_none(c.kind), "free_form_answers", False)
    ]
    out: dict[int, frozenset[int]] = {}
    if not free_form:
        return out
    rows = list(
        Assignment.objects.filter(
            hit__campaign_id__in=free_form, hit__is_gold=False, status__in=ANSWERED
        )
        .exclude(answer__isnull=True)
        .values_list("pk", "hit__campaign_id", "worker_id", "answer")
    )
    by_campaign: dict[int, list[tuple[int, int, Any]]] = {}
    for pk, campaign_id, worker_id, answer in rows:
        by_campaign.setdefault(campaign_id, []).append((pk, worker_id, answer))
    for items in by_campaign.values():
        copies = duplicate_submissions((w, a) for _, w, a in items)
        if not copies:
            continue
        for pk, worker_id, answer in items:
            workers = copies.get(answer_digest(answer))
            if workers:
                out[pk] = frozenset(workers - {worker_id})
    return out


def _kind_or_none(name: str) -> Any:
    try:
        return get_kind(name)
    except KindValidationError:
        return None


def campaigns_of_client(*, client: Any) -> QuerySet[Campaign]:
    return Campaign.objects.filter(owner_client=client)


def owned_by_requester(user: Any, prefix: str = "") -> Q:
    """What a requester manages in the admin: rows of their campaigns and of their robots'
    campaigns (``prefix`` is the path to the owner fields, e.g. ``"hit__campaign__"``); a
    superuser sees everything."""
    if user.is_superuser:
        return Q()
    return Q(**{f"{prefix}owner_user": user}) | Q(**{f"{prefix}owner_client__owner": user})


# --------------------------------------------------------------------------- supervision


def supervised_q(user: Any, prefix: str = "") -> Q | None:
    """The campaigns ``user`` supervises as a Q (``prefix`` leads to the campaign), or None
    for a user without a :class:`~hits.models.SupervisorGrant`. A grant with no requester
    (made by a platform admin) covers every campaign; one with a requester that requester's."""
    if user is None or not getattr(user, "is_authenticated", False):
        return None
    grants = list(
        SupervisorGrant.objects.filter(worker=user).values_list(
            "requester_user_id", "requester_client_id"
        )
    )
    if not grants:
        return None
    if any(u is None and c is None for u, c in grants):
        return Q()
    users = [u for u, _ in grants if u is not None]
    clients = [c for _, c in grants if c is not None]
    q = Q(**{f"{prefix}pk__in": []})
    if users:
        q |= Q(**{f"{prefix}owner_user_id__in": users})
    if clients:
        q |= Q(**{f"{prefix}owner_client_id__in": clients})
    return q


def is_supervisor(user: Any) -> bool:
    return supervised_q(user) is not None


def campaigns_supervised_by(user: Any) -> QuerySet[Campaign]:
    q = supervised_q(user)
    if q is None:
        return Campaign.objects.none()
    return Campaign.objects.filter(q)


@dataclass(frozen=True)
class QueueItem:
    """A HIT in the adjudication queue and why it is there."""

    hit: HIT
    campaign: Campaign
    flag: str
    answers: int


def _weak_outline(hit: HIT, campaign: Campaign, answers: list[Any]) -> str | None:
    result = get_kind("outline").aggregate(hit.payload, answers, config=campaign.config)
    min_iou = float(settings.SUPERVISION_MIN_IOU)
    for obj in result["objects"]:
        if obj["support"] < 2:
            return f"“{obj['name']}” was outlined by 1 of {len(answers)} workers"
        if obj["agreement"] < min_iou:
            return (
                f"outlines of “{obj['name']}” agree poorly: IoU {obj['agreement']:.2f} "
                f"(below {min_iou:g})"
            )
    flags = result["all_done"]
    if any(flags) and not all(flags):
        return f"{sum(flags)} of {len(flags)} workers said all done"
    return None


def _weak_group(hit: HIT, campaign: Campaign, answers: list[Any]) -> str | None:
    result = get_kind("group").aggregate(hit.payload, answers, config=campaign.config)
    scores = result["answer_ari"]
    if not scores:
        return None
    mean = float(np.mean(scores))
    limit = float(settings.SUPERVISION_MIN_ARI)
    if mean < limit:
        return f"the bins agree poorly with the clustering: mean ARI {mean:.2f} (below {limit:g})"
    return None


def _weak_grade(hit: HIT, campaign: Campaign, answers: list[Any]) -> str | None:
    result = get_kind("grade").aggregate(hit.payload, answers, config=campaign.config)
    limit = float(settings.SUPERVISION_GRADE_SPREAD)
    wide = [(row["spread"], item) for item, row in result["items"].items() if row["spread"] > limit]
    if not wide:
        return None
    spread, item = max(wide)
    return f"the grades of {item} spread {spread:g} points (more than {limit:g})"


def _weak_categorical(hit: HIT, campaign: Campaign, answers: list[Any]) -> str | None:
    from crowdplatform.quality.posterior import decide

    kind = get_kind(campaign.kind)
    label_of = getattr(kind, "categorical_label", None)
    categories = getattr(kind, "categories", None)
    if not (callable(label_of) and callable(categories)):
        return None
    classes = list(categories(hit.payload, campaign.config))
    matches = [(i, label_of(a, hit.payload)) for i, a in enumerate(answers)]
    result = decide(matches, classes, None, min_matches=1)
    best = max(result.posterior[c] for c in classes)
    limit = float(settings.SUPERVISION_MIN_POSTERIOR)
    if best < limit:
        return f"the most likely answer has a posterior of {best:.2f} (below {limit:g})"
    return None


WEAKNESS = {"outline": _weak_outline, "group": _weak_group, "grade": _weak_grade}


def hit_weakness(*, hit: HIT, campaign: Campaign, answers: list[Any]) -> str | None:
    """Why the answers of one HIT call for a supervisor (disagreeing grades, low IoU, low
    ARI, low posterior; thresholds ``SUPERVISION_*``), or None. Needs two answers."""
    if len(answers) < 2:
        return None
    check = WEAKNESS.get(campaign.kind, _weak_categorical)
    return check(hit, campaign, answers)


#: Statuses of the answers the queue weighs (rejected ones were already judged).
QUEUE_STATUSES = (S.SUBMITTED, S.APPROVED)


def adjudication_queue(*, user: Any, limit: int = 50, scan: int = 400) -> list[QueueItem]:
    """The HITs a supervisor should look at, newest first: not gold, not decided, in a
    campaign the user supervises, with at least two answers that disagree
    (:func:`hit_weakness`). The ``scan`` newest answered HITs are weighed (the queue is a
    page, not a report); the user's own HITs are left out (nobody judges their own work).
    """
    q = supervised_q(user, "campaign__")
    if q is None:
        return []
    answered = Count("assignments", filter=Q(assignments__status__in=QUEUE_STATUSES))
    mine = Assignment.objects.filter(hit=OuterRef("pk"), worker=user)
    hits = (
        HIT.objects.filter(q, is_gold=False, adjudication__isnull=True)
        .annotate(n_answers=answered)
        .filter(n_answers__gte=2)
        .exclude(Exists(mine))
        .select_related("campaign")
        .order_by("-id")[:scan]
    )
    hit_list = list(hits)
    rows = Assignment.objects.filter(hit__in=hit_list, status__in=QUEUE_STATUSES).order_by(
        "submitted_at", "id"
    )
    by_hit: dict[int, list[Any]] = {}
    for hit_id, answer in rows.values_list("hit_id", "answer"):
        by_hit.setdefault(hit_id, []).append(answer)
    out = []
    for hit in hit_list:
        answers = by_hit.get(hit.pk, [])
        try:
            flag = hit_weakness(hit=hit, campaign=hit.campaign, answers=answers)
        except (KindValidationError, KeyError, TypeError, ValueError):
            flag = "the answers cannot be combined"
        if flag:
            out.append(QueueItem(hit=hit, campaign=hit.campaign, flag=flag, answers=len(answers)))
            if len(out) >= limit:
                break
    return out
