"""The supervisor's pages (seed 002 §II-C): the adjudication queue and one item to decide.

Only workers holding a :class:`~hits.models.SupervisorGrant` see them: anybody else gets a
403 page; a HIT of a campaign the supervisor does not supervise is a 404 (another
requester's items are not even confirmed to exist). The decision is posted to the item's
page and applied by :func:`hits.services.supervision.adjudication_decide`.
"""

from __future__ import annotations

from django.contrib import messages
from django.contrib.auth.decorators import login_required
from django.core.exceptions import PermissionDenied
from django.http import Http404, HttpRequest, HttpResponse
from django.shortcuts import redirect, render
from django.views.decorators.http import require_http_methods

from crowdplatform.core.errors import ApplicationError, http_status_of

from .kinds import get_kind
from .models import HIT, Adjudication, Assignment
from .selectors import adjudication_queue, campaigns_supervised_by, hit_weakness, is_supervisor
from .services.supervision import ANSWERED, adjudication_decide, consensus_answer

S = Assignment.Status


def _supervisor_only(request: HttpRequest) -> None:
    if not is_supervisor(request.user):
        raise PermissionDenied("Only supervisors may adjudicate.")


@login_required
@require_http_methods(["GET"])
def supervise_queue(request: HttpRequest) -> HttpResponse:
    _supervisor_only(request)
    decided = (
        Adjudication.objects.filter(supervisor=request.user)
        .select_related("campaign")
        .order_by("-created_at")[:20]
    )
    return render(
        request,
        "hits/supervise_queue.html",
        {"items": adjudication_queue(user=request.user), "decided": decided},
    )


def _render_answer(kind, answer, payload) -> str:
    try:
        return kind.render_answer(answer, payload)
    except (KeyError, TypeError, ValueError):
        return ""


@login_required
@require_http_methods(["GET", "POST"])
def supervise_item(request: HttpRequest, hit_id: int) -> HttpResponse:
    _supervisor_only(request)
    hit = (
        HIT.objects.filter(pk=hit_id, campaign__in=campaigns_supervised_by(request.user))
        .select_related("campaign")
        .first()
    )
    if hit is None:
        raise Http404("No such item.")
    campaign = hit.campaign
    kind = get_kind(campaign.kind)
    answered = list(
        Assignment.objects.filter(hit=hit, status__in=ANSWERED).order_by("submitted_at", "pk")
    )
    errors: list[str] = []
    status = 200
    if request.method == "POST":
        decision, _, raw = (request.POST.get("choice") or "").partition(":")
        try:
            adjudication_decide(
                supervisor=request.user,
                hit=hit,
                decision=decision,
                reason=request.POST.get("reason", ""),
                assignment_id=int(raw) if raw.isdigit() else None,
                flag=request.POST.get("flag", ""),
            )
        except ApplicationError as exc:
            errors.append(exc.detail)
            status = http_status_of(exc)
        else:
            messages.success(request, f"Decision recorded for HIT #{hit.pk}.")
            return redirect("hits:supervise")
    usable = [a.answer for a in answered if a.status != S.REJECTED]
    try:
        consensus = consensus_answer(campaign=campaign, hit=hit, answers=usable)
    except (KeyError, TypeError, ValueError):
        consensus = None
    adjudication = Adjudication.objects.filter(hit=hit).select_related("supervisor").first()
    context = {
        "hit": hit,
        "campaign": campaign,
        "kind_label": kind.label,
        "flag": hit_weakness(hit=hit, campaign=campaign, answers=usable) or "",
        "answers": [
            {"assignment": a, "html": _render_answer(kind, a.answer, hit.payload), "n": n}
            for n, a in enumerate(answered, start=1)
        ],
        "consensus_html": (
            _render_answer(kind, consensus, hit.payload) if consensus is not None else ""
        ),
        "adjudication": adjudication,
        "own_work": any(a.worker_id == request.user.pk for a in answered),
        "errors": errors,
        "posted": request.POST if request.method == "POST" else {},
    }
    return render(request, "hits/supervise_item.html", context, status=status)
