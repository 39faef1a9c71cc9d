"""Gold scoring, spammers and worker blocks (seed 002 §II-C).

* A gold HIT's answer is compared with its ``gold_answer`` using the kind's
  ``gold_match(answer, gold_answer) -> bool`` if the kind defines it, else canonical
  JSON equality (:func:`crowdplatform.quality.spam.canonical_answer`).
* The worker's gold record is counted over every campaign of the same requester (user or
  robot client); :func:`crowdplatform.quality.spam.is_spammer` decides with the
  submitting campaign's ``spam_min_gold`` and ``spam_max_error_rate``.
* A declared spammer has all their submitted, not yet reviewed work for that requester
  rejected, and is blocked by that requester (they no longer see its HITs).
"""

from __future__ import annotations

import inspect
from typing import Any

from django.db import IntegrityError, transaction
from django.db.models import Count, Q
from django.utils import timezone

from crowdplatform.quality.spam import canonical_answer, is_spammer
from hits.kinds import get_kind
from hits.models import Assignment, Campaign, GoldResult, WorkerBlock

SPAMMER_FEEDBACK = "Rejected automatically: repeated wrong answers on control items."


def requester_of(campaign: Campaign) -> dict[str, Any]:
    """The campaign's owner as WorkerBlock keyword arguments."""
    if campaign.owner_client_id:
        return {"requester_client_id": campaign.owner_client_id}
    return {"requester_user_id": campaign.owner_user_id}


def _same_requester(campaign: Campaign, prefix: str = "") -> Q:
    if campaign.owner_client_id:
        return Q(**{f"{prefix}owner_client_id": campaign.owner_client_id})
    return Q(**{f"{prefix}owner_user_id": campaign.owner_user_id})


def worker_is_blocked(*, campaign: Campaign, worker: Any) -> bool:
    return WorkerBlock.objects.filter(worker=worker, **requester_of(campaign)).exists()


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
    try:
        with transaction.atomic():
            return WorkerBlock.objects.get_or_create(
                worker=worker, **lookup, defaults={"reason": reason[:500]}
            )
    except IntegrityError:  # a concurrent block won the race
        return WorkerBlock.objects.get(worker=worker, **lookup), False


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
    """The kind's ``gold_match``; a kind whose ``gold_match`` takes ``config`` (e.g. an IoU
    threshold the campaign sets) gets the campaign's."""
    kind = get_kind(kind_name)
    match = getattr(kind, "gold_match", None)
    if callable(match):
        if config is not None and "config" in inspect.signature(match).parameters:
            return bool(match(answer, gold_answer, config=config))
        return bool(match(answer, gold_answer))
    return canonical_answer(answer) == canonical_answer(gold_answer)


def gold_record_of(*, campaign: Campaign, worker: Any) -> tuple[int, int]:
    """(correct, total) gold answers of the worker for the campaign's requester."""
    counts = GoldResult.objects.filter(
        Q(worker=worker) & _same_requester(campaign, "campaign__")
    ).aggregate(total=Count("id"), correct=Count("id", filter=Q(correct=True)))
    return counts["correct"] or 0, counts["total"] or 0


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
    if is_spammer(
        right,
        total,
        max_error_rate=campaign.spam_max_error_rate,
        min_gold=campaign.spam_min_gold,
    ):
        worker_declare_spammer(
            campaign=campaign,
            worker=assignment.worker,
            reason=f"spammer: {total - right} wrong of {total} gold answers",
        )
    return result


@transaction.atomic
def worker_declare_spammer(*, campaign: Campaign, worker: Any, reason: str) -> int:
    """Reject all the worker's unreviewed work for this requester and block them.

    Returns how many assignments were rejected.
    """
    rejected = Assignment.objects.filter(
        Q(worker=worker, status=Assignment.Status.SUBMITTED)
        & _same_requester(campaign, "hit__campaign__")
    ).update(
        status=Assignment.Status.REJECTED, reviewed_at=timezone.now(), feedback=SPAMMER_FEEDBACK
    )
    worker_block_for_campaign(campaign=campaign, worker=worker, reason=reason)
    return rejected
