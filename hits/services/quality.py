"""Gold scoring, spammers, worker blocks and dynamic overlap (seed 002 §II-C).

Gold
    A gold HIT's answer is compared with its ``gold_answer`` by the kind's
    ``gold_match(answer, gold_answer, config) -> bool`` if the kind defines it (rate:
    within ±1 on at least 8 of 10 ratings; build: the same model anywhere on the grid),
    else by canonical JSON equality (:func:`crowdplatform.quality.spam.canonical_answer`).

The spam rule
    The worker's gold record is counted over every campaign of the same requester (user or
    robot client). :func:`crowdplatform.quality.spam.is_spammer_wilson` decides with the
    submitting campaign's ``spam_min_gold`` (K, default 3) and ``spam_max_upper`` (default
    0.4): a spammer is a worker with at least K gold answers whose 95 % Wilson upper bound
    of gold accuracy is below the limit. A raw error rate above 50 % blocked about 3 % of
    good workers; the bound needs e.g. 0 right of 6, 1 of 10 or 4 of 20.

A declared spammer (:func:`worker_declare_spammer`)
    For that requester: every submitted assignment is rejected; every approved one whose
    ledger entries are not paid out yet is rejected too and each such entry (reward,
    bonuses) is taken back by a ``reversal`` entry of the opposite amount -- nothing is
    deleted; already paid work stays approved. The worker is blocked for that requester.
    A platform admin can block a worker platform-wide (:func:`worker_block_platform`).

Dynamic overlap (:func:`hit_overlap_update`)
    Run after each *submitted* answer of a plain HIT of a campaign with
    ``max_assignments_per_hit`` (submitted rather than approved: approval waits for review
    or the auto-approval delay, often days, and a campaign would end before its unsure
    HITs got their extra answers; a rejected answer leaves the evidence when it is
    rejected). When every slot the HIT has is answered and the answers (submitted and
    approved) are not confident, the HIT gets one more slot, up to the maximum:

    * categorical kinds (``categorical_label(answer, payload)`` and ``categories(payload,
      config)``): the posterior of the winner (:func:`crowdplatform.quality.posterior.decide`
      with each worker's gold reliability for this requester, a Beta(4, 1) prior, so a
      worker without gold counts at 0.8) below ``overlap_confidence``;
    * rating kinds (``rating_vector(answer, payload)``): the 95 % interval of some mean
      rating wider than ``overlap_max_width``
      (:func:`crowdplatform.quality.overlap.ratings_overlap`).

    Other kinds (free-form answers) have no dynamic overlap.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from decimal import Decimal
from typing import Any

from django.db import IntegrityError, transaction
from django.db.models import Count, F, Q
from django.utils import timezone

from crowdplatform.quality.overlap import OverlapDecision, categorical_overlap, ratings_overlap
from crowdplatform.quality.posterior import PlayerSkill, decide
from crowdplatform.quality.spam import canonical_answer, is_spammer_wilson
from hits.kinds import get_kind
from hits.models import (
    HIT,
    LIVE_STATUSES,
    Assignment,
    Campaign,
    GoldResult,
    LedgerEntry,
    WorkerBlock,
)

S = Assignment.Status
SPAMMER_FEEDBACK = "Rejected automatically: repeated wrong answers on control items."
#: Beta prior of a worker's reliability in dynamic overlap: 4 right, 1 wrong (mean 0.8).
RELIABILITY_PRIOR = (4, 1)


def requester_of(campaign: Campaign) -> dict[str, Any]:
    """The campaign's owner as WorkerBlock keyword arguments."""
    if campaign.owner_client_id:
        return {"requester_client_id": campaign.owner_client_id}
    return {"requester_user_id": campaign.owner_user_id}


def _same_requester(campaign: Campaign, prefix: str = "") -> Q:
    if campaign.owner_client_id:
        return Q(**{f"{prefix}owner_client_id": campaign.owner_client_id})
    return Q(**{f"{prefix}owner_user_id": campaign.owner_user_id})


PLATFORM_BLOCK = Q(requester_user__isnull=True, requester_client__isnull=True)


def worker_is_blocked(*, campaign: Campaign, worker: Any) -> bool:
    """Blocked by the campaign's requester, or platform-wide."""
    return (
        WorkerBlock.objects.filter(worker=worker)
        .filter(Q(**requester_of(campaign)) | PLATFORM_BLOCK)
        .exists()
    )


def _block(worker: Any, lookup: dict[str, Any], reason: str) -> tuple[WorkerBlock, bool]:
    try:
        with transaction.atomic():
            return WorkerBlock.objects.get_or_create(
                worker=worker, **lookup, defaults={"reason": reason[:500]}
            )
    except IntegrityError:  # a concurrent block won the race
        return WorkerBlock.objects.get(worker=worker, **lookup), False


def worker_block(
    *, worker: Any, requester_user: Any = None, requester_client: Any = None, reason: str = ""
) -> tuple[WorkerBlock, bool]:
    """Block a worker for one requester (idempotent). Returns (block, created)."""
    if (requester_user is None) == (requester_client is None):
        raise ValueError("a block belongs to exactly one requester: a user or a robot client")
    lookup = (
        {"requester_client": requester_client}
        if requester_client is not None
        else {"requester_user": requester_user}
    )
    return _block(worker, lookup, reason)


def worker_block_platform(*, worker: Any, reason: str = "") -> tuple[WorkerBlock, bool]:
    """Block a worker for every requester (a platform admin's decision; idempotent)."""
    return _block(worker, {"requester_user": None, "requester_client": None}, reason)


def worker_block_for_campaign(
    *, campaign: Campaign, worker: Any, reason: str = ""
) -> tuple[WorkerBlock, bool]:
    """Block the worker for the campaign's owner."""
    if campaign.owner_client_id:
        return worker_block(worker=worker, requester_client=campaign.owner_client, reason=reason)
    return worker_block(worker=worker, requester_user=campaign.owner_user, reason=reason)


def worker_unblock(*, block: WorkerBlock) -> None:
    WorkerBlock.objects.filter(pk=block.pk).delete()


def gold_matches(
    *, kind_name: str, answer: Any, gold_answer: Any, config: dict[str, Any] | None = None
) -> bool:
    """Whether an answer passes a gold item: the kind's ``gold_match`` if it has one (a
    ``gold_match`` with a ``config`` parameter gets the campaign's, e.g. the rate kind's
    tolerance or the outline kind's IoU threshold), else canonical JSON equality."""
    kind = get_kind(kind_name)
    match = getattr(kind, "gold_match", None)
    if callable(match):
        if "config" in inspect.signature(match).parameters:
            return bool(match(answer, gold_answer, config=config or {}))
        return bool(match(answer, gold_answer))  # a kind written before configs
    return canonical_answer(answer) == canonical_answer(gold_answer)


def gold_record_of(*, campaign: Campaign, worker: Any) -> tuple[int, int]:
    """(correct, total) gold answers of the worker for the campaign's requester."""
    counts = GoldResult.objects.filter(
        Q(worker=worker) & _same_requester(campaign, "campaign__")
    ).aggregate(total=Count("id"), correct=Count("id", filter=Q(correct=True)))
    return counts["correct"] or 0, counts["total"] or 0


def spam_verdict(*, campaign: Campaign, correct: int, total: int) -> bool:
    """The campaign's spam rule on a gold record (Wilson upper bound, module doc)."""
    return is_spammer_wilson(
        correct,
        total,
        max_upper=float(campaign.spam_max_upper),
        min_gold=campaign.spam_min_gold,
    )


@transaction.atomic
def gold_record(*, assignment: Assignment) -> GoldResult:
    """Score a submitted gold assignment; declare the worker a spammer if need be."""
    assignment = Assignment.objects.select_related("hit__campaign", "worker").get(pk=assignment.pk)
    hit, campaign = assignment.hit, assignment.hit.campaign
    correct = gold_matches(
        kind_name=campaign.kind,
        answer=assignment.answer,
        gold_answer=hit.gold_answer,
        config=campaign.config,
    )
    result, _ = GoldResult.objects.get_or_create(
        assignment=assignment,
        defaults={"worker": assignment.worker, "campaign": campaign, "correct": correct},
    )
    right, total = gold_record_of(campaign=campaign, worker=assignment.worker)
    if spam_verdict(campaign=campaign, correct=right, total=total):
        worker_declare_spammer(
            campaign=campaign,
            worker=assignment.worker,
            reason=f"spammer: {right} right of {total} gold answers",
        )
    return result


def gold_result_score(
    *, assignment: Assignment, campaign: Campaign, correct: bool, source: str
) -> GoldResult:
    """Score an assignment as gold without a gold HIT (a supervisor's decision, trivial
    work): one ``GoldResult`` per assignment, then the spam rule as for gold HITs."""
    result, _ = GoldResult.objects.get_or_create(
        assignment=assignment,
        defaults={
            "worker_id": assignment.worker_id,
            "campaign": campaign,
            "correct": correct,
            "source": source,
        },
    )
    right, total = gold_record_of(campaign=campaign, worker=assignment.worker_id)
    if spam_verdict(campaign=campaign, correct=right, total=total):
        worker_declare_spammer(
            campaign=campaign,
            worker=assignment.worker,
            reason=f"spammer: {right} right of {total} gold answers",
        )
    return result


@dataclass(frozen=True)
class SpammerOutcome:
    """What declaring a spammer did."""

    rejected: int  # submitted assignments rejected
    reversed: int  # approved (unpaid) assignments rejected
    reversal_entries: int
    reversed_amount: Decimal  # the sum taken back (>= 0)


@transaction.atomic
def worker_declare_spammer(
    *, campaign: Campaign, worker: Any, reason: str, now=None
) -> SpammerOutcome:
    """Reject all the worker's work for this requester, reverse what is unpaid, block them.

    The worker's assignments of the requester are locked (``SELECT ... FOR UPDATE``) first,
    so an approval running at the same time either finishes before (and its reward is
    reversed here) or finds the assignment rejected.
    """
    now = now or timezone.now()
    mine = Q(worker=worker) & _same_requester(campaign, "hit__campaign__")
    rows = list(
        Assignment.objects.select_for_update()
        .filter(mine, status__in=[S.SUBMITTED, S.APPROVED])
        .order_by("pk")
        .values_list("pk", "status")
    )
    submitted = [pk for pk, status in rows if status == S.SUBMITTED]
    approved = [pk for pk, status in rows if status == S.APPROVED]
    paid = set(
        LedgerEntry.objects.filter(assignment_id__in=approved, paid_at__isnull=False).values_list(
            "assignment_id", flat=True
        )
    )
    unpaid = [pk for pk in approved if pk not in paid]
    fields = {"status": S.REJECTED, "reviewed_at": now, "feedback": SPAMMER_FEEDBACK}
    rejected = Assignment.objects.filter(pk__in=submitted, status=S.SUBMITTED).update(**fields)
    reversed_ = Assignment.objects.filter(pk__in=unpaid, status=S.APPROVED).update(**fields)
    entries = list(
        LedgerEntry.objects.filter(
            assignment_id__in=[*unpaid, *submitted],
            kind__in=[LedgerEntry.Kind.REWARD, LedgerEntry.Kind.BONUS],
            paid_at__isnull=True,
            reversal__isnull=True,
        ).order_by("pk")
    )
    LedgerEntry.objects.bulk_create(
        [
            LedgerEntry(
                worker_id=e.worker_id,
                amount=-e.amount,
                kind=LedgerEntry.Kind.REVERSAL,
                assignment_id=e.assignment_id,
                campaign_id=e.campaign_id,
                reverses=e,
                reason=f"{e.kind} taken back: {reason}"[:500],
            )
            for e in entries
            if e.amount > 0
        ]
    )
    worker_block_for_campaign(campaign=campaign, worker=worker, reason=reason)
    taken = [e for e in entries if e.amount > 0]
    return SpammerOutcome(
        rejected=rejected,
        reversed=reversed_,
        reversal_entries=len(taken),
        reversed_amount=sum((e.amount for e in taken), Decimal("0.00")),
    )


# --------------------------------------------------------------------------- overlap


def worker_reliability(*, campaign: Campaign, worker_id: int) -> float:
    """Posterior mean of the worker's gold accuracy for this requester (Beta(4, 1) prior)."""
    right, total = gold_record_of(campaign=campaign, worker=worker_id)
    a, b = RELIABILITY_PRIOR
    return (right + a) / (total + a + b)


def overlap_decision(
    *, campaign: Campaign, hit: HIT, answers: list[tuple[int, Any]]
) -> OverlapDecision | None:
    """Whether the HIT's answers ``[(worker_id, answer)]`` call for another one; None when
    the kind has no dynamic overlap or the campaign no maximum."""
    cap = campaign.max_assignments_per_hit
    if not cap:
        return None
    kind = get_kind(campaign.kind)
    rating_vector = getattr(kind, "rating_vector", None)
    label_of = getattr(kind, "categorical_label", None)
    categories = getattr(kind, "categories", None)
    if callable(rating_vector):
        rows = [list(rating_vector(answer, hit.payload)) for _, answer in answers]
        if not rows:
            return None
        return ratings_overlap(
            rows,
            max_width=float(campaign.overlap_max_width),
            max_assignments=cap,
            min_answers=min(campaign.assignments_per_hit, cap),
        )
    if callable(label_of) and callable(categories):
        classes = list(categories(hit.payload, campaign.config))
        matches = [(worker, label_of(answer, hit.payload)) for worker, answer in answers]
        skills = {
            worker: PlayerSkill(reliability=worker_reliability(campaign=campaign, worker_id=worker))
            for worker, _ in matches
        }
        result = decide(
            matches, classes, skills, min_matches=1, accept_confidence=campaign.overlap_confidence
        )
        return categorical_overlap(
            [result.posterior[c] for c in classes],
            len(matches),
            target=float(campaign.overlap_confidence),
            max_assignments=cap,
            min_answers=min(campaign.assignments_per_hit, cap),
        )
    return None


def hit_overlap_update(*, hit: HIT) -> OverlapDecision | None:
    """Give the HIT one more slot if all its slots are answered and the answers are not
    confident, up to the campaign's ``max_assignments_per_hit`` (module doc).

    The HIT row is locked (the lock :func:`assignment_accept` takes), so two submissions
    racing add one slot, not two. Returns the decision (None when nothing was decided).
    """
    with transaction.atomic():
        locked = HIT.objects.select_for_update().select_related("campaign").get(pk=hit.pk)
        campaign = locked.campaign
        cap = campaign.max_assignments_per_hit
        if locked.is_gold or not cap or cap <= campaign.assignments_per_hit:
            return None
        slots = campaign.assignments_per_hit + locked.extra_assignments
        live_statuses = (
            [s for s in LIVE_STATUSES if s != S.REJECTED]
            if campaign.republish_rejected
            else list(LIVE_STATUSES)
        )
        counts = Assignment.objects.filter(hit=locked).aggregate(
            live=Count("pk", filter=Q(status__in=live_statuses)),
            working=Count("pk", filter=Q(status=S.ACCEPTED)),
        )
        if counts["live"] < slots or counts["working"]:
            return None  # a slot is free or someone is still at work: wait for their answer
        answers = list(
            Assignment.objects.filter(hit=locked, status__in=[S.SUBMITTED, S.APPROVED])
            .order_by("submitted_at", "pk")
            .values_list("worker_id", "answer")
        )
        decision = overlap_decision(campaign=campaign, hit=locked, answers=answers)
        if decision is not None and decision.more and slots < cap:
            HIT.objects.filter(pk=locked.pk).update(extra_assignments=F("extra_assignments") + 1)
        return decision
