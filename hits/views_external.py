"""Mechanical Turk ExternalQuestion mode of the task page.

MTurk shows ``/hits/external/<hit_id>/`` in an iframe with the query parameters
``assignmentId``, ``hitId``, ``workerId`` and ``turkSubmitTo``:

* only HITs published with ``mturk_publish`` (with an MTurk id) are found; any other id is
  a 404, since the page needs no login;
* ``assignmentId=ASSIGNMENT_ID_NOT_AVAILABLE`` (or no assignmentId): the worker is
  previewing -- the task is shown with its inputs disabled;
* otherwise (only for HITs published with ``mturk_publish``, whose MTurk id must equal
  ``hitId``) the MTurk worker is mapped to a local user ``mturk:<workerId>`` (created on
  first sight, with no usable password), a local assignment is accepted for them, and the
  task page posts back here; the answer is validated and recorded like any other, then a
  small page posts ``assignmentId`` (and the answer) to ``<turkSubmitTo>/mturk/externalSubmit``
  with a form that submits itself (JavaScript; a button if scripts are off).

The page is framed by mturk.com, so it is exempt from X-Frame-Options, and it cannot rely
on a session or CSRF cookie inside a third-party iframe: a POST is authorised by the
(assignmentId, workerId) pair MTurk gave, which must match the stored assignment.
``turkSubmitTo`` must be one of ``settings.MTURK_SUBMIT_HOSTS`` (default: the production
and sandbox worker sites), so the page never posts answers to an arbitrary host.
"""

from __future__ import annotations

import json
import re
from urllib.parse import urlsplit

from django.conf import settings
from django.contrib.auth import get_user_model
from django.http import HttpRequest, HttpResponse
from django.shortcuts import get_object_or_404, render
from django.views.decorators.clickjacking import xframe_options_exempt
from django.views.decorators.csrf import csrf_exempt
from django.views.decorators.http import require_http_methods

from .exceptions import HitRefused
from .kinds import KindValidationError
from .models import HIT, Assignment
from .services import assignment_accept, assignment_submit
from .views import error_lines, parse_answer, task_context

ASSIGNMENT_ID_NOT_AVAILABLE = "ASSIGNMENT_ID_NOT_AVAILABLE"
DEFAULT_SUBMIT_HOSTS = ("https://www.mturk.com", "https://workersandbox.mturk.com")
MTURK_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
EXTERNAL_BASE = "hits/external_base.html"


def submit_hosts() -> tuple[str, ...]:
    return tuple(settings.MTURK_SUBMIT_HOSTS)


def external_submit_url(turk_submit_to: str) -> str | None:
    """``<turkSubmitTo>/mturk/externalSubmit`` if turkSubmitTo is an allowed host, else None."""
    parts = urlsplit(turk_submit_to.strip())
    origin = f"{parts.scheme}://{parts.netloc}"
    if parts.scheme not in ("https", "http") or origin not in submit_hosts():
        return None
    return origin + "/mturk/externalSubmit"


def mturk_user(worker_id: str):
    """The local user standing for an MTurk worker (created with no usable password)."""
    user_model = get_user_model()
    user, created = user_model.objects.get_or_create(username=f"mturk:{worker_id}")
    if created:
        user.set_unusable_password()
        user.save(update_fields=["password"])
    return user


def _problem(request: HttpRequest, message: str, status: int) -> HttpResponse:
    return render(
        request,
        "hits/external_message.html",
        {"message": message, "base_template": EXTERNAL_BASE},
        status=status,
    )


@csrf_exempt
@xframe_options_exempt
@require_http_methods(["GET", "POST"])
def external_question(request: HttpRequest, hit_id: int) -> HttpResponse:
    # Only HITs published with mturk_publish exist here: anyone may load this page without
    # signing in, so other HITs (drafts, other owners' campaigns) are not found.
    hit = get_object_or_404(
        HIT.objects.select_related("campaign").exclude(mturk_hit_id=""), pk=hit_id
    )
    params = request.GET
    assignment_id = params.get("assignmentId", "").strip()
    worker_id = params.get("workerId", "").strip()
    mturk_hit_id = params.get("hitId", "").strip()
    if hit.mturk_hit_id and mturk_hit_id and mturk_hit_id != hit.mturk_hit_id:
        return _problem(request, "This page belongs to another HIT.", 400)

    if assignment_id in ("", ASSIGNMENT_ID_NOT_AVAILABLE):
        if request.method == "POST":
            return _problem(request, "Accept the HIT before submitting.", 400)
        context = task_context(
            hit=hit, assignment=None, preview=True, form_action="", base_template=EXTERNAL_BASE
        )
        context["external"] = True
        return render(request, "hits/task.html", context)

    if not hit.mturk_hit_id or mturk_hit_id != hit.mturk_hit_id:
        # Work is accepted only for HITs published with mturk_publish, from MTurk's frame.
        return _problem(request, "This HIT is not open on Mechanical Turk.", 400)
    if not MTURK_ID.match(assignment_id) or not MTURK_ID.match(worker_id):
        return _problem(request, "Missing or malformed assignmentId / workerId.", 400)
    submit_url = external_submit_url(params.get("turkSubmitTo", ""))
    if submit_url is None:
        return _problem(request, "turkSubmitTo is missing or not a Mechanical Turk site.", 400)

    user = mturk_user(worker_id)
    assignment = Assignment.objects.filter(hit=hit, worker=user).first()
    if assignment is None:
        if request.method == "POST":
            return _problem(request, "No accepted assignment to submit.", 400)
        try:
            assignment = assignment_accept(hit=hit, worker=user, mturk_assignment_id=assignment_id)
        except HitRefused as refusal:
            return _problem(request, refusal.message, 409)
    elif assignment.mturk_assignment_id != assignment_id:
        if assignment.status != Assignment.Status.ACCEPTED or request.method == "POST":
            return _problem(request, "You have already worked on this HIT.", 409)
        # MTurk gave the same worker a new assignment id (re-accepted): adopt it.
        Assignment.objects.filter(pk=assignment.pk).update(mturk_assignment_id=assignment_id)
        assignment.mturk_assignment_id = assignment_id
    assignment = Assignment.objects.select_related("hit__campaign").get(pk=assignment.pk)

    def page(errors=None, status=200) -> HttpResponse:
        active = assignment.status == Assignment.Status.ACCEPTED
        context = task_context(
            hit=hit,
            assignment=assignment,
            preview=not active,
            form_action=request.get_full_path() if active else "",
            errors=errors,
            base_template=EXTERNAL_BASE,
        )
        context["external"] = True
        return render(request, "hits/task.html", context, status=status)

    if request.method == "GET":
        if assignment.status != Assignment.Status.ACCEPTED:
            return _problem(request, f"This assignment is {assignment.status}.", 409)
        return page()

    try:
        answer = parse_answer(request.POST.get("answer"))
        assignment = assignment_submit(assignment=assignment, answer=answer)
    except KindValidationError as exc:
        return page(errors=error_lines(exc.errors), status=400)
    except HitRefused as refusal:
        return _problem(request, refusal.message, 409)
    return render(
        request,
        "hits/mturk_submit.html",
        {
            "submit_url": submit_url,
            "assignment_id": assignment_id,
            "answer_json": json.dumps(assignment.answer, separators=(",", ":")),
            "base_template": EXTERNAL_BASE,
        },
    )
