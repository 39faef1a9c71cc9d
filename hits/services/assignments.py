"""The assignment state machine.

``accepted -> submitted -> approved | rejected``; ``accepted -> returned | expired``.
Every transition is one status-checked UPDATE (``... WHERE status = 'accepted'``), so a
transition happens at most once even when a beat task and a person race, and running a
beat task twice changes nothing the second time.
"""

from __future__ import annotations

from typing import Any

from django.db import IntegrityError, transaction
from django.utils import timezone

from crowdplatform.quality.spam import is_blank
from hits import events
from hits.exceptions import HitRefused
from hits.kinds import KindValidationError, get_kind
from hits.models import HIT, LIVE_STATUSES, Assignment, Campaign, GoldSource, LedgerEntry
from hits.qualifications import describe, unmet_requirements, worker_record

from .outline import outline_image_advance
from .pipelines import pipeline_nudge
from .quality import gold_record, gold_result_score, hit_overlap_update, worker_is_blocked

S = Assignment.Status
#: The feedback of work rejected as blank or trivial starts with this.
TRIVIAL_PREFIX = "Rejected automatically: "


def live_statuses(campaign: Campaign) -> tuple[str, ...]:
    """Statuses that hold a slot of a HIT of this campaign."""
    if campaign.republish_rejected:
        return tuple(s for s in LIVE_STATUSES if s != S.REJECTED)
    return LIVE_STATUSES


def campaign_check_open(*, campaign: Campaign, now=None) -> None:
    """Refuse (HitRefused) when the campaign takes no new accepts."""
    now = now or timezone.now()
    if campaign.status == Campaign.Status.PAUSED:
        raise HitRefused("paused", f"“{campaign.title}” is paused by its requester; try later.")
    if campaign.status != Campaign.Status.PUBLISHED:
        raise HitRefused("closed", f"“{campaign.title}” is not open for work.")
    if campaign.expires_at is not None and campaign.expires_at <= now:
        raise HitRefused("expired", f"“{campaign.title}” has ended: its lifetime is over.")


def worker_check_eligible(*, campaign: Campaign, worker: Any) -> None:
    """Refuse (HitRefused) a blocked or unqualified worker."""
    if worker_is_blocked(campaign=campaign, worker=worker):
        raise HitRefused("blocked", "The requester of this campaign does not accept your work.")
    unmet = unmet_requirements(campaign=campaign, record=worker_record(worker=worker))
    if unmet:
        reasons = "; ".join(describe(r) for r in unmet)
        raise HitRefused(
            "not_qualified", f"You are not qualified for “{campaign.title}”: {reasons}."
        )


def assignment_accept(
    *, hit: HIT, worker: Any, now=None, mturk_assignment_id: str = ""
) -> Assignment:
    """A worker takes a HIT. Never twice the same HIT, never more than the campaign asks.

    The HIT row is locked (``SELECT ... FOR UPDATE``) while the live assignments are
    counted and the new one inserted, so concurrent accepts are serialised per HIT.
    """
    now = now or timezone.now()
    with transaction.atomic():
        locked = HIT.objects.select_for_update().get(pk=hit.pk)
        campaign = Campaign.objects.get(pk=locked.campaign_id)
        campaign_check_open(campaign=campaign, now=now)
        worker_check_eligible(campaign=campaign, worker=worker)
        if Assignment.objects.filter(hit=locked, worker=worker).exists():
            raise HitRefused("already_done", "You have already worked on this HIT.")
        # Overdue assignments of this HIT free their slots now, not at the next beat run.
        Assignment.objects.filter(hit=locked, status=S.ACCEPTED, deadline__lt=now).update(
            status=S.EXPIRED
        )
        if not locked.is_gold:
            live = Assignment.objects.filter(hit=locked, status__in=live_statuses(campaign)).count()
            if live >= campaign.assignments_per_hit + locked.extra_assignments:
                raise HitRefused("full", "This HIT has all the workers it needs; pick another one.")
        try:
            with transaction.atomic():
                return Assignment.objects.create(
                    hit=locked,
                    worker=worker,
                    status=S.ACCEPTED,
                    accepted_at=now,
                    deadline=now + campaign.assignment_duration,
                    mturk_assignment_id=mturk_assignment_id,
                )
        except IntegrityError:
            raise HitRefused("already_done", "You have already worked on this HIT.") from None


def _expire_if_overdue(assignment: Assignment, now) -> bool:
    return (
        Assignment.objects.filter(pk=assignment.pk, status=S.ACCEPTED, deadline__lt=now).update(
            status=S.EXPIRED
        )
        == 1
    )


def assignment_submit(*, assignment: Assignment, answer: Any, now=None) -> Assignment:
    """Record the worker's answer (validated by the kind). Gold answers are scored.

    Raises HitRefused when the assignment is no longer accepted or its time is up (it
    is then marked expired), and KindValidationError for a bad or blank answer (the
    assignment stays accepted, the worker can fix it). A plain HIT of a campaign with
    dynamic overlap may get one more slot (:func:`hits.services.quality.hit_overlap_update`). A robot client's campaign with a
    ``callback_url`` is told (``assignment.submitted``) in the same transaction.
    """
    now = now or timezone.now()
    assignment = Assignment.objects.select_related("hit__campaign").get(pk=assignment.pk)
    hit, campaign = assignment.hit, assignment.hit.campaign
    if assignment.status != S.ACCEPTED:
        raise HitRefused(
            "not_active", f"This assignment is {assignment.status}; it cannot be submitted."
        )
    if assignment.deadline < now:
        _expire_if_overdue(assignment, now)
        raise HitRefused("expired", "Time is up: this assignment expired before it was submitted.")
    if worker_is_blocked(campaign=campaign, worker=assignment.worker_id):
        raise HitRefused("blocked", "The requester of this campaign does not accept your work.")
    cleaned = get_kind(campaign.kind).validate_answer(answer, hit.payload, campaign.config)
    if is_blank(cleaned):
        raise KindValidationError({"answer": "The answer is empty: nothing was done."})
    with transaction.atomic():
        updated = Assignment.objects.filter(pk=assignment.pk, status=S.ACCEPTED).update(
            status=S.SUBMITTED,
            answer=cleaned,
            submitted_at=now,
            auto_approve_at=now + campaign.auto_approval_delay,
        )
        if updated != 1:
            raise HitRefused("not_active", "This assignment is no longer active.")
        if hit.is_gold:
            gold_record(assignment=assignment)  # reads the submitted row itself
        assignment.refresh_from_db()
        events.delivery_for_submission(assignment=assignment, campaign=campaign)
    if not hit.is_gold and campaign.max_assignments_per_hit:
        # after the submission's own transaction: it locks the HIT row, which accepts
        # take before the assignment rows (one lock order)
        hit_overlap_update(hit=hit)
    assignment_trivial_check(assignment=assignment)
    assignment.refresh_from_db()
    return assignment


def trivial_reason_of(*, campaign: Campaign, hit: HIT, answer: Any) -> str | None:
    """The kind's reason why ``answer`` is trivial work (``trivial_reason(answer, payload,
    gold_answer)``; the gold answer on gold HITs, else None), or None."""
    hook = getattr(get_kind(campaign.kind), "trivial_reason", None)
    if not callable(hook):
        return None
    return hook(answer, hit.payload, hit.gold_answer if hit.is_gold else None)


def assignment_trivial_check(*, assignment: Assignment) -> str | None:
    """Blank or trivial work (seed 002 §II-C) is rejected right after its submission.

    When the kind calls the submitted answer trivial (the same grade for every item; every
    crop in one bin while the gold shows several objects; *all done* without an outline on
    a gold image that has objects) the assignment is rejected with the reason as its
    feedback (the worker sees it on *My work*) and counts as a wrong gold answer
    (``GoldResult.source="trivial"``; a gold HIT was scored already), which the spam rule
    reads. Returns the reason, or None when the answer stands.
    """
    row = Assignment.objects.select_related("hit__campaign", "worker").get(pk=assignment.pk)
    if row.status != S.SUBMITTED:
        return None
    campaign = row.hit.campaign
    reason = trivial_reason_of(campaign=campaign, hit=row.hit, answer=row.answer)
    if not reason:
        return None
    with transaction.atomic():
        if not assignment_reject(assignment=row, feedback=f"{TRIVIAL_PREFIX}{reason}"):
            return None
        if not row.hit.is_gold:
            gold_result_score(
                assignment=row, campaign=campaign, correct=False, source=GoldSource.TRIVIAL
            )
    return reason


def assignment_return(*, assignment: Assignment) -> bool:
    """The worker gives the HIT back (its slot goes back to the pool)."""
    return (
        Assignment.objects.filter(pk=assignment.pk, status=S.ACCEPTED).update(status=S.RETURNED)
        == 1
    )


def assignments_expire_overdue(*, now=None) -> int:
    """Accepted assignments past their deadline become expired: one idempotent UPDATE."""
    now = now or timezone.now()
    return Assignment.objects.filter(status=S.ACCEPTED, deadline__lt=now).update(status=S.EXPIRED)


@transaction.atomic
def assignment_approve(
    *, assignment: Assignment, feedback: str = "", allow_rejected: bool = False, now=None
) -> bool:
    """submitted (or, overturning a rejection, rejected) -> approved, and the reward goes
    into the worker's ledger -- once per assignment (database constraint)."""
    now = now or timezone.now()
    sources = [S.SUBMITTED, S.REJECTED] if allow_rejected else [S.SUBMITTED]
    fields: dict[str, Any] = {"status": S.APPROVED, "reviewed_at": now}
    if feedback:
        fields["feedback"] = feedback
    if Assignment.objects.filter(pk=assignment.pk, status__in=sources).update(**fields) != 1:
        return False
    assignment = Assignment.objects.select_related("hit__campaign").get(pk=assignment.pk)
    campaign = assignment.hit.campaign
    LedgerEntry.objects.get_or_create(
        assignment=assignment,
        kind=LedgerEntry.Kind.REWARD,
        defaults={
            "worker_id": assignment.worker_id,
            "amount": campaign.reward,
            "campaign": campaign,
            "reason": feedback[:500],
        },
    )
    outline_image_advance(assignment=assignment)  # outline HITs: re-post the image or retire it
    pipeline_nudge(campaign_id=campaign.pk)  # a pipeline's stage may be complete now
    return True


@transaction.atomic
def assignment_reject(*, assignment: Assignment, feedback: str, now=None) -> bool:
    """submitted -> rejected, with the reason shown to the worker. No reward."""
    now = now or timezone.now()
    rejected = (
        Assignment.objects.filter(pk=assignment.pk, status=S.SUBMITTED).update(
            status=S.REJECTED, reviewed_at=now, feedback=feedback
        )
        == 1
    )
    if rejected:
        outline_image_advance(assignment=assignment)  # a rejection may complete a round too
        pipeline_nudge(campaign_id=Assignment.objects.get(pk=assignment.pk).hit.campaign_id)
    return rejected


def assignments_auto_approve(*, now=None, limit: int = 1000) -> int:
    """Approve submitted work whose auto-approval time has come (idempotent)."""
    now = now or timezone.now()
    ids = list(
        Assignment.objects.filter(status=S.SUBMITTED, auto_approve_at__lte=now)
        .order_by("auto_approve_at")
        .values_list("pk", flat=True)[:limit]
    )
    approved = 0
    for pk in ids:
        approved += assignment_approve(
            assignment=Assignment(pk=pk), feedback="Approved automatically.", now=now
        )
    return approved


def assignment_reaccept(*, assignment: Assignment, now=None) -> Assignment:
    """Take an expired (or returned) assignment up again, with a fresh deadline.

    A worker whose time ran out may want to finish the work they did (the task page keeps
    it): if the campaign is open, they may still work on it, and the HIT has a free slot,
    the same assignment row becomes ``accepted`` again -- one assignment per worker per HIT
    stays true. The HIT row is locked as in :func:`assignment_accept`. Raises HitRefused
    (``not_reopenable``, ``full``, or the campaign's and the worker's own refusals).
    """
    now = now or timezone.now()
    with transaction.atomic():
        locked = HIT.objects.select_for_update().get(pk=assignment.hit_id)
        campaign = Campaign.objects.get(pk=locked.campaign_id)
        current = Assignment.objects.get(pk=assignment.pk)
        if current.status not in (S.EXPIRED, S.RETURNED):
            raise HitRefused(
                "not_reopenable",
                f"This assignment is {current.status}; it cannot be taken up again.",
            )
        campaign_check_open(campaign=campaign, now=now)
        worker_check_eligible(campaign=campaign, worker=current.worker)
        Assignment.objects.filter(hit=locked, status=S.ACCEPTED, deadline__lt=now).update(
            status=S.EXPIRED
        )
        live = Assignment.objects.filter(hit=locked, status__in=live_statuses(campaign)).count()
        if live >= campaign.assignments_per_hit + locked.extra_assignments:
            raise HitRefused("full", "Every slot of this HIT is taken now; try another one.")
        Assignment.objects.filter(pk=current.pk, status__in=(S.EXPIRED, S.RETURNED)).update(
            status=S.ACCEPTED, accepted_at=now, deadline=now + campaign.assignment_duration
        )
        current.refresh_from_db()
        return current
