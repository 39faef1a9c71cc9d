"""Review of assignments in the admin: the answer drawn by its kind, approve, reject with a
reason, bonus, block the worker, export -- on many rows at once, or one by one from the
assignment's page (buttons above the read-only fields).

Copies: for kinds with free-form answers (build grids, outlines) the "copies" column names
the other accounts that submitted exactly the same answer in the campaign
(:func:`hits.selectors.duplicate_answers`), and the "identical answers" filter lists only
those assignments. A platform admin can block workers on the whole platform."""

from __future__ import annotations

import json
from typing import Any

from django.contrib import admin, messages
from django.contrib.admin.helpers import ACTION_CHECKBOX_NAME
from django.contrib.auth import get_user_model
from django.http import HttpRequest, HttpResponse
from django.shortcuts import get_object_or_404, redirect
from django.template.response import TemplateResponse
from django.urls import path, reverse
from django.utils.html import format_html
from django.utils.safestring import mark_safe

from crowdplatform.core.tenancy import TenantAdminMixin

from .exports import export_csv, export_json
from .forms import BonusForm, ReasonForm
from .kinds import KindValidationError, get_kind
from .models import Assignment, Campaign
from .selectors import duplicate_answers
from .selectors import owned_by_requester as owned_filter
from .services import (
    BonusError,
    assignment_approve,
    assignment_reject,
    worker_block_for_campaign,
    worker_block_platform,
    worker_bonus,
)

User = get_user_model()


def rendered_answer(assignment: Assignment) -> str:
    """The kind's HTML for the answer (the kind escapes what it shows; we trust its HTML)."""
    if assignment.answer is None:
        return "—"
    campaign = assignment.hit.campaign
    try:
        html = get_kind(campaign.kind).render_answer(assignment.answer, assignment.hit.payload)
    except (KindValidationError, KeyError, TypeError, ValueError):
        return format_html("<code>{}</code>", json.dumps(assignment.answer)[:300])
    return mark_safe(f'<div class="admin-answer">{html}</div>')  # noqa: S308 (kind output)


class OwnCampaignFilter(admin.SimpleListFilter):
    title = "campaign"
    parameter_name = "campaign"

    def lookups(self, request, model_admin):
        return [
            (c.pk, c.title)
            for c in Campaign.objects.filter(owned_filter(request.user)).order_by("-created_at")
        ]

    def queryset(self, request, queryset):
        return queryset.filter(hit__campaign_id=self.value()) if self.value() else queryset


def _copies_of(request: HttpRequest, campaign_ids: list[int]) -> dict[int, frozenset[int]]:
    """duplicate_answers for these campaigns, computed once per request."""
    cache = request.__dict__.setdefault("_hits_copies", {})
    key = tuple(sorted(set(campaign_ids)))
    if key not in cache:
        cache[key] = duplicate_answers(campaign_ids=list(key))
    return cache[key]


def copies_text(copies: frozenset[int] | None) -> str:
    if not copies:
        return ""
    names = (
        User.objects.filter(pk__in=copies).order_by("username").values_list("username", flat=True)
    )
    listed = list(names[:5])
    more = len(copies) - len(listed)
    return "same answer as " + ", ".join(listed) + (f" and {more} more" if more > 0 else "")


class CopiesFilter(admin.SimpleListFilter):
    """Assignments whose free-form answer another account submitted too."""

    title = "identical answers"
    parameter_name = "copies"

    def lookups(self, request, model_admin):
        return [("yes", "identical to another account's")]

    def queryset(self, request, queryset):
        if self.value() != "yes":
            return queryset
        campaigns = list(queryset.values_list("hit__campaign_id", flat=True).distinct())
        return queryset.filter(pk__in=list(_copies_of(request, campaigns)))


@admin.register(Assignment)
class AssignmentAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = (
        "id",
        "campaign_title",
        "hit_link",
        "worker",
        "status",
        "answer_html",
        "gold",
        "submitted_at",
        "feedback",
    )
    list_filter = ("status", OwnCampaignFilter, "hit__is_gold", CopiesFilter)
    list_select_related = ("hit__campaign", "worker", "gold_result")
    search_fields = ("worker__username", "hit__campaign__title")
    list_per_page = 50
    actions = [
        "approve_selected",
        "reject_selected",
        "bonus_selected",
        "block_workers",
        "block_workers_platform",
        "export_selected_csv",
        "export_selected_json",
    ]
    fields = (
        "campaign_title",
        "hit_link",
        "payload_text",
        "worker",
        "status",
        "answer_html",
        "answer_json",
        "gold",
        "copies",
        "accepted_at",
        "deadline",
        "submitted_at",
        "auto_approve_at",
        "reviewed_at",
        "feedback",
        "earned",
    )
    readonly_fields = fields
    change_form_template = "hits/admin/assignment_change_form.html"

    def get_queryset(self, request):
        return (
            super()
            .get_queryset(request)
            .filter(owned_filter(request.user, "hit__campaign__"))
            .select_related("hit__campaign", "worker")
        )

    def has_add_permission(self, request) -> bool:
        return False

    def has_delete_permission(self, request, obj=None) -> bool:
        return False

    def has_platform_permission(self, request) -> bool:
        """Platform-wide blocks are for platform admins only."""
        return request.user.is_superuser

    def get_list_display(self, request):
        """The columns, with "copies" bound to this request (one duplicate check per
        page, over the campaigns of the listed rows)."""

        @admin.display(description="copies")
        def copies(obj: Assignment) -> str:
            page_campaigns = request.__dict__.get("_hits_page_campaigns")
            if page_campaigns is None:
                page_campaigns = request._hits_page_campaigns = list(
                    self.get_queryset(request).values_list("hit__campaign_id", flat=True).distinct()
                )
            return copies_text(_copies_of(request, page_campaigns).get(obj.pk))

        return (*self.list_display, copies)

    # -- columns ----------------------------------------------------------------------

    @admin.display(description="campaign", ordering="hit__campaign__title")
    def campaign_title(self, obj: Assignment) -> str:
        return obj.hit.campaign.title

    @admin.display(description="HIT", ordering="hit_id")
    def hit_link(self, obj: Assignment) -> str:
        return format_html(
            '<a href="{}">#{}</a>', reverse("admin:hits_hit_change", args=[obj.hit_id]), obj.hit_id
        )

    @admin.display(description="answer")
    def answer_html(self, obj: Assignment) -> str:
        return rendered_answer(obj)

    @admin.display(description="answer (JSON)")
    def answer_json(self, obj: Assignment) -> str:
        return json.dumps(obj.answer, ensure_ascii=False) if obj.answer is not None else "—"

    @admin.display(description="payload")
    def payload_text(self, obj: Assignment) -> str:
        return json.dumps(obj.hit.payload, ensure_ascii=False)

    @admin.display(description="gold")
    def gold(self, obj: Assignment) -> str:
        if not obj.hit.is_gold:
            return ""
        result = getattr(obj, "gold_result", None)
        if result is None:
            return "gold"
        return "gold: right" if result.correct else "gold: WRONG"

    @admin.display(description="copies")
    def copies(self, obj: Assignment) -> str:
        return copies_text(duplicate_answers(campaign_ids=[obj.hit.campaign_id]).get(obj.pk))

    @admin.display(description="earned")
    def earned(self, obj: Assignment) -> str:
        entries = obj.ledger_entries.all()
        return ", ".join(f"{e.kind} ${e.amount}" for e in entries) or "—"

    # -- actions ----------------------------------------------------------------------

    def _intermediate(
        self, request, queryset, *, action: str, title: str, form, intro: str
    ) -> TemplateResponse:
        context = {
            **self.admin_site.each_context(request),
            "opts": self.model._meta,
            "title": title,
            "intro": intro,
            "form": form,
            "queryset": queryset,
            "action": action,
            "action_checkbox_name": ACTION_CHECKBOX_NAME,
        }
        return TemplateResponse(request, "hits/admin/action_form.html", context)

    @admin.action(
        description="Approve selected submitted assignments (pays the reward)",
        permissions=["change"],
    )
    def approve_selected(self, request, queryset) -> None:
        done = sum(assignment_approve(assignment=a) for a in queryset)
        skipped = queryset.count() - done
        self.message_user(
            request,
            f"Approved {done} assignment(s)."
            + (f" {skipped} skipped: not submitted." if skipped else ""),
            messages.SUCCESS if done else messages.WARNING,
        )

    @admin.action(
        description="Reject selected submitted assignments (with a reason)", permissions=["change"]
    )
    def reject_selected(self, request, queryset) -> HttpResponse | None:
        form = ReasonForm(request.POST if "apply" in request.POST else None)
        if form.is_bound and form.is_valid():
            reason = form.cleaned_data["reason"]
            done = sum(assignment_reject(assignment=a, feedback=reason) for a in queryset)
            skipped = queryset.count() - done
            self.message_user(
                request,
                f"Rejected {done} assignment(s)."
                + (f" {skipped} skipped: not submitted." if skipped else ""),
                messages.SUCCESS if done else messages.WARNING,
            )
            return None
        return self._intermediate(
            request,
            queryset,
            action="reject_selected",
            title="Reject assignments",
            form=form,
            intro="The workers see this reason. Only submitted assignments are rejected.",
        )

    @admin.action(description="Pay a bonus for selected assignments", permissions=["change"])
    def bonus_selected(self, request, queryset) -> HttpResponse | None:
        form = BonusForm(request.POST if "apply" in request.POST else None)
        if form.is_bound and form.is_valid():
            paid, problems = 0, []
            for a in queryset:
                try:
                    worker_bonus(
                        assignment=a,
                        amount=form.cleaned_data["amount"],
                        reason=form.cleaned_data["reason"],
                    )
                    paid += 1
                except BonusError as exc:
                    problems.append(str(exc))
            self.message_user(
                request, f"Paid {paid} bonus(es).", messages.SUCCESS if paid else messages.WARNING
            )
            for problem in problems:
                self.message_user(request, f"No bonus: {problem}.", messages.WARNING)
            return None
        return self._intermediate(
            request,
            queryset,
            action="bonus_selected",
            title="Pay a bonus",
            form=form,
            intro="Each selected assignment's worker gets this amount in their ledger.",
        )

    @admin.action(description="Block the workers of selected assignments", permissions=["change"])
    def block_workers(self, request, queryset) -> HttpResponse | None:
        form = ReasonForm(request.POST if "apply" in request.POST else None)
        if form.is_bound and form.is_valid():
            created = 0
            seen: set[tuple[Any, ...]] = set()
            for a in queryset.select_related("hit__campaign", "worker"):
                c = a.hit.campaign
                key = (c.owner_user_id, c.owner_client_id, a.worker_id)
                if key in seen:
                    continue
                seen.add(key)
                _, new = worker_block_for_campaign(
                    campaign=c, worker=a.worker, reason=form.cleaned_data["reason"]
                )
                created += new
            if created:
                self.message_user(
                    request,
                    f"Blocked {created} worker(s); they no longer see these campaigns' requester.",
                    messages.SUCCESS,
                )
            else:
                self.message_user(
                    request, "No new block: these workers were already blocked.", messages.WARNING
                )
            return None
        return self._intermediate(
            request,
            queryset,
            action="block_workers",
            title="Block workers",
            form=form,
            intro="Blocked workers no longer see nor accept the campaign owner's HITs.",
        )

    @admin.action(
        description="Block the workers of selected assignments on the whole platform",
        permissions=["platform"],
    )
    def block_workers_platform(self, request, queryset) -> HttpResponse | None:
        form = ReasonForm(request.POST if "apply" in request.POST else None)
        if form.is_bound and form.is_valid():
            workers = {a.worker for a in queryset.select_related("worker")}
            created = sum(
                worker_block_platform(worker=w, reason=form.cleaned_data["reason"])[1]
                for w in workers
            )
            self.message_user(
                request,
                f"Blocked {created} worker(s) on the whole platform."
                if created
                else "No new block: these workers were already blocked on the platform.",
                messages.SUCCESS if created else messages.WARNING,
            )
            return None
        return self._intermediate(
            request,
            queryset,
            action="block_workers_platform",
            title="Block workers on the whole platform",
            form=form,
            intro="Blocked workers no longer see nor accept anybody's HITs.",
        )

    @admin.action(description="Export selected assignments as CSV")
    def export_selected_csv(self, request, queryset) -> HttpResponse:
        return export_csv(queryset, stem="assignments")

    @admin.action(description="Export selected assignments as JSON")
    def export_selected_json(self, request, queryset) -> HttpResponse:
        return export_json(queryset, stem="assignments")

    # -- one-by-one review from the change page ----------------------------------------

    def get_urls(self):
        return [
            path(
                "<int:assignment_id>/review/",
                self.admin_site.admin_view(self.review_view),
                name="hits_assignment_review",
            ),
            *super().get_urls(),
        ]

    def review_view(self, request: HttpRequest, assignment_id: int) -> HttpResponse:
        assignment = get_object_or_404(self.get_queryset(request), pk=assignment_id)
        back = redirect("admin:hits_assignment_change", assignment.pk)
        if request.method != "POST" or not self.has_change_permission(request, assignment):
            return back
        decision = request.POST.get("decision")
        reason = request.POST.get("reason", "").strip()[:500]
        if decision == "approve":
            ok = assignment_approve(assignment=assignment, feedback=reason, allow_rejected=True)
            text = "Approved; the reward is in the worker's ledger." if ok else "Not approved."
        elif decision == "reject":
            if not reason:
                self.message_user(request, "Give the worker a reason to reject.", messages.ERROR)
                return back
            ok = assignment_reject(assignment=assignment, feedback=reason)
            text = "Rejected." if ok else "Not rejected: only submitted work can be rejected."
        else:
            self.message_user(request, "Unknown decision.", messages.ERROR)
            return back
        self.message_user(request, text, messages.SUCCESS if ok else messages.WARNING)
        return back

    def change_view(self, request, object_id, form_url="", extra_context=None):
        extra = {
            "review_url": reverse("admin:hits_assignment_review", args=[object_id]),
            # every field is read-only: review with the buttons, not "Save"
            "show_save": False,
            "show_save_and_continue": False,
        }
        return super().change_view(request, object_id, form_url, {**extra, **(extra_context or {})})
