"""Supervisors and automatic rejection of trivial work (seed 002 §II-C).

Supervisors
    A :class:`~hits.models.SupervisorGrant` makes a worker a supervisor for one requester's
    campaigns (granted by that requester in the admin) or for every campaign (a grant with
    no requester, made by a platform admin). Supervisors see the adjudication queue page
    (:func:`hits.selectors.adjudication_queue`): HITs whose answers disagree. Opening one
    they see every answer drawn by its kind and decide, with a reason:

    * ``answer`` -- one worker's answer stands;
    * ``consensus`` -- the kind's consensus stands (outline: the merged masks of the objects
      at least half the workers outlined, traced into polygons; group: the clustering; grade: the rounded mean grades; categorical kinds:
      the most likely answer);
    * ``reject_all`` -- no answer is usable.

    :func:`adjudication_decide` records the decision (:class:`~hits.models.Adjudication`,
    one per HIT: it is final), scores every involved answer against it as gold
    (``GoldResult`` with ``source="supervisor"``: it feeds the worker's gold record and
    the spam rule, like a gold HIT), and reviews the answers still submitted (approved
    when they agree with the decision, rejected otherwise, the reason in the feedback the
    worker sees). The decided answer overrides the aggregate in the results
    (:func:`hit_result_with_adjudication`). A supervisor may not decide a HIT they
    answered themselves.

    Agreement with the decision: the kind's gold rule (outline: IoU with each reference
    object; group: ARI), for grade answers every grade within :data:`GRADE_TOLERANCE` of
    the decided one, for other kinds the same canonical answer.

Trivial work
    :func:`hits.services.assignments.assignment_trivial_check` runs right after a submission: when the kind says the
    answer is trivial (``trivial_reason(answer, payload, gold_answer)``: the same grade for
    every item; every crop in one bin while the gold shows several objects; *all done*
    with no outline on a gold image that has objects), the assignment is rejected at once
    with the reason as its feedback (the worker sees it on *My work*) and it counts
    against the worker as a wrong gold answer (``source="trivial"``), which the spam rule
    reads.
"""

from __future__ import annotations

from typing import Any

from django.db import IntegrityError, transaction

from crowdplatform.core.errors import Conflict, Forbidden, InvalidInput
from crowdplatform.quality.spam import canonical_answer
from hits.kinds import get_kind
from hits.kinds.outline import UNNAMED, consensus_of, outline_of
from hits.kinds.outline import clean_config as outline_config
from hits.models import HIT, Adjudication, Assignment, Campaign, GoldSource
from hits.models import SupervisorGrant as Grant
from hits.selectors import campaigns_supervised_by

from .assignments import assignment_approve, assignment_reject
from .quality import gold_matches, gold_result_score

S = Assignment.Status
D = Adjudication.Decision
#: A grade answer agrees with a supervisor's decision when every grade is within this.
GRADE_TOLERANCE = 2
#: Statuses of the answers a supervisor decides between.
ANSWERED = (S.SUBMITTED, S.APPROVED, S.REJECTED)


class AdjudicationRefused(Conflict):
    """The HIT was already decided, or cannot be decided this way."""


class NotASupervisor(Forbidden):
    """The user holds no grant covering this campaign."""


# --------------------------------------------------------------------------- grants


def supervisor_grant(
    *, worker: Any, requester_user: Any = None, requester_client: Any = None, note: str = ""
) -> tuple[Grant, bool]:
    """Make ``worker`` a supervisor for one requester (or, with neither, platform-wide)."""
    lookup = {"requester_user": requester_user, "requester_client": requester_client}
    if requester_user is not None and requester_client is not None:
        raise ValueError("a grant belongs to at most one requester")
    try:
        with transaction.atomic():
            return Grant.objects.get_or_create(worker=worker, **lookup, defaults={"note": note})
    except IntegrityError:
        return Grant.objects.get(worker=worker, **lookup), False


def supervisor_check(*, user: Any, campaign: Campaign) -> None:
    """Refuse (NotASupervisor) a user without a grant covering ``campaign``."""
    if not campaigns_supervised_by(user).filter(pk=campaign.pk).exists():
        raise NotASupervisor("You do not supervise this campaign.", code="not_supervisor")


# --------------------------------------------------------------------------- consensus


def consensus_answer(
    *, campaign: Campaign, hit: HIT, answers: list[dict[str, Any]]
) -> dict[str, Any] | None:
    """The kind's consensus of ``answers`` shaped as an answer (None: the kind has none)."""
    if not answers:
        return None
    kind = get_kind(campaign.kind)
    if campaign.kind == "outline":
        cfg = outline_config(campaign.config)
        polygons = []
        support = (len(answers) + 1) // 2  # objects outlined by at least half the workers
        for obj in consensus_of(
            hit.payload, answers, match_iou=cfg["match_iou"], min_support=support
        ):
            points = outline_of(obj)
            if points is not None and len(points) >= 3:
                polygons.append({"name": obj.name or UNNAMED, "points": points})
        flags = [bool(a.get("all_done")) for a in answers]
        return {"polygons": polygons, "all_done": sum(flags) * 2 > len(flags)}
    if campaign.kind == "group":
        result = kind.aggregate(hit.payload, answers, config=campaign.config)
        return {"bins": [list(b) for b in result["partition"]]}
    if campaign.kind == "grade":
        result = kind.aggregate(hit.payload, answers, config=campaign.config)
        grades = {i: int(round(row["mean"])) for i, row in result["items"].items()}
        return {"grades": grades} if grades else None
    label_of = getattr(kind, "categorical_label", None)
    if callable(label_of):
        counts: dict[str, tuple[int, dict[str, Any]]] = {}
        for a in answers:
            key = canonical_answer(label_of(a, hit.payload))
            n, first = counts.get(key, (0, a))
            counts[key] = (n + 1, first)
        return max(counts.values(), key=lambda t: t[0])[1]
    return None


def answer_agrees(*, campaign: Campaign, answer: Any, decided: Any) -> bool:
    """Whether ``answer`` agrees with the supervisor's ``decided`` answer (module doc)."""
    if campaign.kind == "grade":
        mine = (answer or {}).get("grades") or {}
        ref = (decided or {}).get("grades") or {}
        return bool(ref) and all(
            item in mine and abs(float(mine[item]) - float(g)) <= GRADE_TOLERANCE
            for item, g in ref.items()
        )
    return gold_matches(
        kind_name=campaign.kind, answer=answer, gold_answer=decided, config=campaign.config
    )


# --------------------------------------------------------------------------- scoring


@transaction.atomic
def adjudication_decide(
    *,
    supervisor: Any,
    hit: HIT,
    decision: str,
    reason: str,
    assignment_id: int | None = None,
    flag: str = "",
) -> Adjudication:
    """Record a supervisor's final decision on ``hit`` and apply it (module doc).

    Raises
    ------
    NotASupervisor
        No grant covers the HIT's campaign.
    InvalidInput
        No reason, an unknown decision, or ``answer`` without one of the HIT's answers.
    AdjudicationRefused
        The HIT was already decided, is gold, the supervisor answered it, or the kind has
        no consensus to choose.
    """
    locked = HIT.objects.select_for_update(of=("self",)).select_related("campaign").get(pk=hit.pk)
    campaign = locked.campaign
    supervisor_check(user=supervisor, campaign=campaign)
    reason = (reason or "").strip()
    if not reason:
        raise InvalidInput("Say why: the workers see the reason.", field="reason")
    if not decision:
        raise InvalidInput(
            "Choose an answer, the consensus, or reject every answer.", field="decision"
        )
    if decision not in D.values:
        raise InvalidInput(f"unknown decision {decision!r}", field="decision")
    if locked.is_gold:
        raise AdjudicationRefused("Gold HITs have their answer already.", code="gold")
    if Adjudication.objects.filter(hit=locked).exists():
        raise AdjudicationRefused("This item was already decided.", code="decided")
    answered = list(
        Assignment.objects.filter(hit=locked, status__in=ANSWERED)
        .select_related("worker")
        .order_by("submitted_at", "pk")
    )
    if any(a.worker_id == supervisor.pk for a in answered):
        raise AdjudicationRefused("You answered this HIT yourself.", code="own_work")
    chosen: Assignment | None = None
    decided: dict[str, Any] | None = None
    if decision == D.ANSWER:
        chosen = next((a for a in answered if a.pk == assignment_id), None)
        if chosen is None:
            raise InvalidInput("Pick one of the answers shown.", field="assignment")
        decided = chosen.answer
    elif decision == D.CONSENSUS:
        usable = [a.answer for a in answered if a.status != S.REJECTED]
        decided = consensus_answer(campaign=campaign, hit=locked, answers=usable)
        if decided is None:
            raise AdjudicationRefused(
                "There is no consensus to choose for this item.", code="no_consensus"
            )
    adjudication = Adjudication.objects.create(
        hit=locked,
        campaign=campaign,
        supervisor=supervisor,
        decision=decision,
        assignment=chosen,
        answer=decided,
        reason=reason[:500],
        flag=flag[:300],
    )
    for a in answered:
        if decision == D.REJECT_ALL:
            correct = False
        elif chosen is not None and a.pk == chosen.pk:
            correct = True
        else:
            correct = answer_agrees(campaign=campaign, answer=a.answer, decided=decided)
        if a.status == S.SUBMITTED:
            if correct:
                assignment_approve(assignment=a, feedback=f"Approved by a supervisor: {reason}")
            else:
                assignment_reject(assignment=a, feedback=f"Rejected by a supervisor: {reason}")
        gold_result_score(
            assignment=a, campaign=campaign, correct=correct, source=GoldSource.SUPERVISOR
        )
    return adjudication


def hit_result_with_adjudication(hit: HIT, aggregate: Any) -> tuple[Any, dict[str, Any] | None]:
    """``(aggregate, adjudication)``: a decided HIT's aggregate is the supervisor's answer."""
    if not _has_adjudication(hit):
        return aggregate, None
    adjudication = hit.adjudication
    body = {
        "decision": adjudication.decision,
        "assignment_id": adjudication.assignment_id,
        "answer": adjudication.answer,
        "reason": adjudication.reason,
        "supervisor_id": adjudication.supervisor_id,
        "decided_at": adjudication.created_at,
    }
    return {"adjudicated": True, "answer": adjudication.answer}, body


def _has_adjudication(hit: HIT) -> bool:
    try:
        return hit.adjudication is not None
    except Adjudication.DoesNotExist:
        return False
