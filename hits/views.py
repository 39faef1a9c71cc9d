"""Worker pages: the HIT list, preview, accept, the task page, submit, return, my work,
qualification tests. The MTurk ExternalQuestion view lives in :mod:`hits.views_external`.

Every refusal is a Django message saying why (expired, not qualified, already done,
full, blocked, campaign paused) and a redirect to the list.
"""

from __future__ import annotations

import json
from typing import Any

from django.contrib import messages
from django.contrib.auth.decorators import login_required
from django.db.models import Prefetch
from django.http import HttpRequest, HttpResponse
from django.shortcuts import get_object_or_404, redirect, render
from django.urls import reverse
from django.utils import timezone
from django.views.decorators.http import require_GET, require_http_methods, require_POST

from crowdplatform.core.parsers import MAX_JSON_DEPTH, json_depth
from crowdplatform.core.text import find_unsafe_text

from .exceptions import HitRefused
from .forms import QualificationTestForm
from .kinds import KindValidationError, get_kind
from .models import HIT, Assignment, Campaign, QualificationType
from .selectors import (
    assignment_active_of,
    assignments_of_worker,
    campaigns_available_for,
    campaigns_locked_for,
    earnings_by_assignment,
    earnings_of,
    gold_feedback_for,
    hit_next_for,
    is_supervisor,
    requester_name,
)
from .services import (
    assignment_accept,
    assignment_reaccept,
    assignment_return,
    assignment_submit,
    campaign_check_open,
    qualification_retake_check,
    qualification_test_grade,
    worker_check_eligible,
)

S = Assignment.Status


def _refuse(request: HttpRequest, refusal: HitRefused) -> HttpResponse:
    messages.error(request, refusal.message)
    return redirect("hits:list")


def error_lines(errors: dict[str, Any]) -> list[str]:
    """KindValidationError.errors as sentences: ``cells: at least one block``."""
    lines = []
    for field, message in errors.items():
        text = "; ".join(map(str, message)) if isinstance(message, list | tuple) else str(message)
        lines.append(text if field in ("answer", "__all__") else f"{field}: {text}")
    return lines


def parse_answer(raw: str | None) -> Any:
    """The posted ``answer`` field as JSON, or KindValidationError naming ``answer``."""
    if raw is None or not raw.strip():
        raise KindValidationError({"answer": "No answer was sent: finish the task first."})
    if json_depth(raw, at_least=MAX_JSON_DEPTH) > MAX_JSON_DEPTH:
        raise KindValidationError({"answer": f"At most {MAX_JSON_DEPTH} levels of nesting."})
    try:
        answer = json.loads(raw)
    except ValueError:
        raise KindValidationError({"answer": "The answer is not valid JSON."}) from None
    unsafe = find_unsafe_text(answer, root="answer")
    if unsafe is not None:
        raise KindValidationError({"answer": f"{unsafe.field} {unsafe.problem}"})
    return answer


def task_context(
    *,
    hit: HIT,
    assignment: Assignment | None,
    preview: bool,
    form_action: str,
    errors: list[str] | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """What the wrapper (templates/hits/task.html) and the kind template get."""
    campaign = hit.campaign
    kind = get_kind(campaign.kind)
    seconds_left = None
    if assignment is not None and assignment.status == S.ACCEPTED:
        # to the millisecond: the page's countdown reaches 0 when the deadline has passed
        seconds_left = max(0.0, round((assignment.deadline - timezone.now()).total_seconds(), 3))
    return {
        "hit": hit,
        "payload": hit.payload,
        "config": campaign.config,
        "campaign": campaign,
        "assignment": assignment,
        "preview": preview,
        "form_action": form_action,
        "kind_template": kind.template,
        "kind_label": kind.label,
        "requester": requester_name(campaign),
        "seconds_left": seconds_left,
        "errors": errors or [],
        **extra,
    }


@login_required
@require_GET
def hit_list(request: HttpRequest) -> HttpResponse:
    offers = campaigns_available_for(worker=request.user)
    active = (
        assignments_of_worker(worker=request.user)
        .filter(status=S.ACCEPTED, deadline__gte=timezone.now())
        .order_by("deadline")
    )
    return render(
        request,
        "hits/list.html",
        {
            "offers": offers,
            "active": active,
            "locked": campaigns_locked_for(worker=request.user),
        },
    )


@login_required
@require_GET
def hit_preview(request: HttpRequest, hit_id: int) -> HttpResponse:
    hit = get_object_or_404(HIT.objects.select_related("campaign"), pk=hit_id)
    active = assignment_active_of(worker=request.user, hit=hit)
    if active is not None:
        return redirect("hits:task", assignment_id=active.pk)
    try:
        campaign_check_open(campaign=hit.campaign)
        worker_check_eligible(campaign=hit.campaign, worker=request.user)
    except HitRefused as refusal:
        return _refuse(request, refusal)
    done_before = Assignment.objects.filter(hit=hit, worker=request.user).exists()
    if done_before:
        messages.info(request, "You have already worked on this HIT.")
    return render(
        request,
        "hits/task.html",
        task_context(
            hit=hit, assignment=None, preview=True, form_action="", done_before=done_before
        ),
    )


@login_required
@require_POST
def hit_accept(request: HttpRequest, hit_id: int) -> HttpResponse:
    hit = get_object_or_404(HIT, pk=hit_id)
    active = assignment_active_of(worker=request.user, hit=hit)
    if active is not None:
        return redirect("hits:task", assignment_id=active.pk)
    try:
        assignment = assignment_accept(hit=hit, worker=request.user)
    except HitRefused as refusal:
        # A double click: the other request created the assignment while this one waited
        # for the HIT's lock. That is the worker's own, just-accepted work: go there.
        active = assignment_active_of(worker=request.user, hit=hit)
        if refusal.code == "already_done" and active is not None:
            return redirect("hits:task", assignment_id=active.pk)
        return _refuse(request, refusal)
    return redirect("hits:task", assignment_id=assignment.pk)


@login_required
@require_POST
def campaign_accept_next(request: HttpRequest, campaign_id: int) -> HttpResponse:
    """Accept the next HIT of this campaign the worker may do."""
    campaign = get_object_or_404(Campaign, pk=campaign_id)
    try:
        campaign_check_open(campaign=campaign)
        worker_check_eligible(campaign=campaign, worker=request.user)
    except HitRefused as refusal:
        return _refuse(request, refusal)
    for _ in range(3):  # another worker may take the last slot first: try the next HIT
        hit = hit_next_for(worker=request.user, campaign=campaign)
        if hit is None:
            break
        try:
            assignment = assignment_accept(hit=hit, worker=request.user)
        except HitRefused as refusal:
            if refusal.code == "full":
                continue
            return _refuse(request, refusal)
        return redirect("hits:task", assignment_id=assignment.pk)
    messages.info(request, f"No HITs of “{campaign.title}” are left for you. Thank you!")
    return redirect("hits:list")


def _own_assignment(request: HttpRequest, assignment_id: int) -> Assignment:
    """The signed-in worker's assignment; anybody else's is a 404."""
    return get_object_or_404(
        Assignment.objects.select_related("hit__campaign"), pk=assignment_id, worker=request.user
    )


def _expired_redirect(request: HttpRequest, assignment: Assignment) -> HttpResponse | None:
    """An overdue assignment expires now; its page says so and offers to take it up again
    (the kind's draft in this browser is keyed by the assignment, so it comes back too)."""
    if assignment.status == S.ACCEPTED and assignment.deadline < timezone.now():
        Assignment.objects.filter(pk=assignment.pk, status=S.ACCEPTED).update(status=S.EXPIRED)
        response = _render_expired(request, assignment, "")
        response.status_code = 200
        return response
    return None


def _render_task(
    request: HttpRequest, assignment: Assignment, *, errors: list[str] | None = None, status=200
) -> HttpResponse:
    active = assignment.status == S.ACCEPTED
    kept = request.session.pop(f"hits-kept-{assignment.pk}", "") if active else ""
    if not kept and errors is not None and active:
        kept = request.POST.get("answer", "")  # a refused answer stays on the page
    context = task_context(
        hit=assignment.hit,
        assignment=assignment,
        preview=not active,
        form_action=reverse("hits:submit", args=[assignment.pk]) if active else "",
        errors=errors,
        gold_feedback=None if active else gold_feedback_for(assignment=assignment),
        kept_answer=kept,
    )
    return render(request, "hits/task.html", context, status=status)


@login_required
@require_GET
def assignment_task(request: HttpRequest, assignment_id: int) -> HttpResponse:
    assignment = _own_assignment(request, assignment_id)
    expired = _expired_redirect(request, assignment)
    if expired is not None:
        return expired
    return _render_task(request, assignment)  # a finished one says its status on the page


@login_required
@require_POST
def assignment_submit_view(request: HttpRequest, assignment_id: int) -> HttpResponse:
    assignment = _own_assignment(request, assignment_id)
    try:
        answer = parse_answer(request.POST.get("answer"))
        assignment = assignment_submit(assignment=assignment, answer=answer)
    except KindValidationError as exc:
        return _render_task(request, assignment, errors=error_lines(exc.errors), status=400)
    except HitRefused as refusal:
        if refusal.code == "expired":
            return _render_expired(request, assignment, request.POST.get("answer", ""))
        return _refuse(request, refusal)
    campaign = assignment.hit.campaign
    if assignment.status == S.REJECTED:  # blank or trivial work, rejected at once
        messages.error(request, f"Your answer was not accepted. {assignment.feedback}")
        return redirect("hits:my-work")
    messages.success(
        request,
        f"Submitted — thank you! ${campaign.reward} will be credited when the requester "
        "approves your work.",
    )
    feedback = gold_feedback_for(assignment=assignment)
    if feedback is not None:  # training: the task page shows the expected answer
        messages.info(
            request,
            "That was a control item and your answer was "
            + ("right." if feedback.correct else "wrong: compare it with the expected answer."),
        )
        return redirect("hits:task", assignment_id=assignment.pk)
    if request.POST.get("next") == "1":
        return campaign_accept_next(request, campaign.pk)
    return redirect("hits:list")


def _render_expired(request: HttpRequest, assignment: Assignment, kept: str) -> HttpResponse:
    """The time ran out before the submit: the page again, the work in it, and the offer to
    take the HIT up again (409: nothing was recorded)."""
    assignment.refresh_from_db()
    context = task_context(
        hit=assignment.hit,
        assignment=assignment,
        preview=True,
        form_action="",
        expired=True,
        kept_answer=kept[:200_000],
    )
    return render(request, "hits/task.html", context, status=409)


@login_required
@require_POST
def assignment_reaccept_view(request: HttpRequest, assignment_id: int) -> HttpResponse:
    """Take an expired assignment up again, keeping the work the page sends along."""
    assignment = _own_assignment(request, assignment_id)
    try:
        assignment = assignment_reaccept(assignment=assignment)
    except HitRefused as refusal:
        messages.error(request, refusal.message)
        kept = request.POST.get("answer", "")
        if kept:  # the work stays on screen even when the HIT cannot be taken up
            return _render_expired(request, assignment, kept)
        return redirect("hits:list")
    kept = request.POST.get("answer", "")
    if kept:
        request.session[f"hits-kept-{assignment.pk}"] = kept[:200_000]
    messages.success(request, "You have the HIT again, with a new deadline: your work is back.")
    return redirect("hits:task", assignment_id=assignment.pk)


@login_required
@require_POST
def assignment_return_view(request: HttpRequest, assignment_id: int) -> HttpResponse:
    assignment = _own_assignment(request, assignment_id)
    if assignment_return(assignment=assignment):
        messages.info(request, "HIT returned: someone else can do it now.")
    else:
        messages.error(request, f"This assignment is {assignment.status}: nothing to return.")
    return redirect("hits:list")


@login_required
@require_GET
def my_work(request: HttpRequest) -> HttpResponse:
    assignments = list(assignments_of_worker(worker=request.user).order_by("-accepted_at")[:500])
    earned = earnings_by_assignment(worker=request.user)
    for a in assignments:
        a.earned = earned.get(a.pk)
    return render(
        request,
        "hits/my_work.html",
        {
            "assignments": assignments,
            "earnings": earnings_of(worker=request.user),
            "is_supervisor": is_supervisor(request.user),
        },
    )


@login_required
@require_GET
def qualification_list(request: HttpRequest) -> HttpResponse:
    scores = {s.qualification_type_id: s for s in request.user.qualification_scores.all()}
    types = list(QualificationType.objects.filter(is_active=True))
    for qt in types:
        qt.my_score = scores.get(qt.pk)
        qt.locked = ""  # why the test cannot be taken now (a retake delay, one attempt only)
        if qt.my_score is not None and not qt.my_score.passed:
            try:
                qualification_retake_check(qualification_type=qt, worker=request.user)
            except HitRefused as refusal:
                qt.locked = refusal.message
    return render(request, "hits/qualifications.html", {"types": types})


@login_required
@require_http_methods(["GET", "POST"])
def qualification_test(request: HttpRequest, type_id: int) -> HttpResponse:
    qtype = get_object_or_404(
        QualificationType.objects.prefetch_related(Prefetch("questions")),
        pk=type_id,
        is_active=True,
    )
    try:
        qualification_retake_check(qualification_type=qtype, worker=request.user)
    except HitRefused as refusal:
        messages.error(request, refusal.message)
        return redirect("hits:qualifications")
    form = QualificationTestForm(request.POST or None, questions=list(qtype.questions.all()))
    if request.method == "POST" and form.is_valid():
        try:
            score = qualification_test_grade(
                qualification_type=qtype, worker=request.user, choices=form.choices()
            )
        except HitRefused as refusal:
            messages.error(request, refusal.message)
            return redirect("hits:qualifications")
        if score.passed:
            messages.success(
                request, f"You passed “{qtype.name}” with {score.score} %. New HITs may be open."
            )
            return redirect("hits:list")
        messages.error(
            request,
            f"You scored {score.score} %, below the pass mark of {qtype.pass_mark} %."
            + (" You may retake it later." if qtype.retake_delay is not None else ""),
        )
        return redirect("hits:qualifications")
    return render(request, "hits/qualification_test.html", {"qtype": qtype, "form": form})
