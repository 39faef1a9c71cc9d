"""The requester's workplace for campaigns (Django admin).

A requester sees and manages only their own campaigns and those of their robot clients
(superusers see everything). Campaigns: kind-specific config validated by the kind,
qualification requirements inline, bulk HIT upload (CSV/JSON, all-or-nothing), publish /
pause / finish on many rows, a progress column, CSV/JSON result exports. Review of
assignments (approve, reject with a reason, bonus, block) lives in :mod:`hits.admin_review`.
"""

from __future__ import annotations

import json

from django.contrib import admin, messages
from django.db.models import Q
from django.http import HttpRequest, HttpResponse
from django.shortcuts import get_object_or_404, redirect
from django.template.response import TemplateResponse
from django.urls import path, reverse
from django.utils.html import format_html

from crowdplatform.core.errors import ApplicationError
from crowdplatform.core.tenancy import TenantAdminMixin, TenantInlineMixin

from .datasets import demonstrations, demonstrations_csv, demonstrations_json
from .exports import download, export_csv, export_json
from .forms import CampaignAdminForm, HitUploadForm, QualificationQuestionForm
from .kinds import KindValidationError, get_kind, kind_choices
from .models import (
    HIT,
    QUALITY_FIELDS,
    Assignment,
    Campaign,
    LedgerEntry,
    QualificationQuestion,
    QualificationRequirement,
    QualificationScore,
    QualificationType,
    WorkerBlock,
)
from .selectors import campaigns_with_progress, progress_of
from .selectors import owned_by_requester as owned_filter
from .services import (
    CampaignStateError,
    campaign_create,
    campaign_finish,
    campaign_pause,
    campaign_publish,
    campaign_update,
    hits_add,
    qualification_score_grant,
)
from .uploads import UploadError, parse_upload


class QualificationRequirementInline(TenantInlineMixin, admin.TabularInline):
    model = QualificationRequirement
    extra = 0
    fields = ("system", "qualification_type", "comparator", "value")

    def formfield_for_foreignkey(self, db_field, request, **kwargs):
        if db_field.name == "qualification_type":
            kwargs["queryset"] = QualificationType.objects.filter(
                owned_filter(request.user), is_active=True
            )
        return super().formfield_for_foreignkey(db_field, request, **kwargs)


def _config_help() -> str:
    lines = []
    for name, label in kind_choices():
        try:
            default = get_kind(name).validate_config({})
        except KindValidationError:
            continue
        lines.append(f"{label} ({name}): {json.dumps(default)}")
    return "Kind-specific settings as JSON, checked by the kind. Defaults: " + "; ".join(lines)


@admin.register(Campaign)
class CampaignAdmin(TenantAdminMixin, admin.ModelAdmin):
    form = CampaignAdminForm
    list_display = (  # progress early: on a laptop the last columns need scrolling
        "title",
        "status",
        "progress",
        "kind",
        "owner_name",
        "reward",
        "per_hit",
        "created_at",
    )
    list_filter = ("status", "kind")
    search_fields = ("title", "description")
    readonly_fields = (
        "status",
        "owner_name",
        "callback_url",
        "progress",
        "tools",
        "created_at",
        "published_at",
        "expires_at",
    )
    inlines = [QualificationRequirementInline]
    actions = [
        "publish",
        "pause",
        "finish",
        "export_results_csv",
        "export_results_json",
        "export_demonstrations_csv",
        "export_demonstrations_json",
        "export_coco",
    ]
    fieldsets = (
        (None, {"fields": ("kind", "title", "description", "instructions", "config")}),
        (
            "Batch",
            {
                "fields": (
                    "reward",
                    "assignments_per_hit",
                    "assignment_duration",
                    "lifetime",
                    "auto_approval_delay",
                    "republish_rejected",
                )
            },
        ),
        ("Quality control", {"fields": QUALITY_FIELDS}),
        (
            "State",
            {
                "fields": (
                    "status",
                    "owner_name",
                    "callback_url",
                    "progress",
                    "tools",
                    "created_at",
                    "published_at",
                    "expires_at",
                )
            },
        ),
    )

    def get_queryset(self, request):
        qs = super().get_queryset(request).filter(owned_filter(request.user))
        return campaigns_with_progress(qs.select_related("owner_user", "owner_client"))

    def get_fieldsets(self, request, obj=None):
        """One fieldset per kind with settings (only the campaign's kind once it has one)."""
        sets = list(super().get_fieldsets(request, obj))
        labels = dict(kind_choices())
        for kind_name, names in CampaignAdminForm.kind_settings.items():
            if obj is not None and obj.pk and obj.kind != kind_name:
                continue
            sets.insert(
                1 + len([s for s in sets if str(s[0]).endswith("settings")]),
                (
                    f"{labels.get(kind_name, kind_name)}: {kind_name} settings",
                    {
                        "fields": names,
                        "description": f"Used when the kind is {kind_name}; a changed "
                        "field overrides the same key of the JSON settings.",
                    },
                ),
            )
        return sets

    def get_form(self, request, obj=None, change=False, **kwargs):
        form = super().get_form(request, obj, change, **kwargs)
        if "config" in form.base_fields:
            form.base_fields["config"].help_text = _config_help()
        return form

    def get_changeform_initial_data(self, request) -> dict:
        """A new campaign starts from the usual batch settings (20 min, a week, 3 days)."""
        return {
            "assignment_duration": "00:20:00",
            "lifetime": "7 00:00:00",
            "auto_approval_delay": "3 00:00:00",
            **super().get_changeform_initial_data(request),
        }

    def save_model(self, request, obj: Campaign, form, change: bool) -> None:
        """Write through the services (the form ran the same checks); a new campaign
        belongs to the requester who made it."""
        fields = form.service_fields()
        if change:
            saved = campaign_update(campaign=obj, **fields)
        else:
            saved = campaign_create(**fields, owner_user=request.user)
        # The admin goes on with ``obj`` (inlines, the log entry, the redirect).
        for field in Campaign._meta.concrete_fields:
            setattr(obj, field.attname, getattr(saved, field.attname))
        obj._state.adding = False
        obj._state.db = saved._state.db

    def changeform_view(self, request, object_id=None, form_url="", extra_context=None):
        """A refusal the form could not foresee (e.g. the campaign was published while
        the form was open) rolls the whole save back and says why."""
        try:
            return super().changeform_view(request, object_id, form_url, extra_context)
        except ApplicationError as exc:
            self.message_user(request, f"Not saved: {exc.detail}", messages.ERROR)
            return redirect(request.get_full_path())

    @admin.display(description="owner")
    def owner_name(self, obj: Campaign) -> str:
        if obj.owner_client_id:
            return f"robot {obj.owner_client}"
        return str(obj.owner_user) if obj.owner_user_id else "—"

    @admin.display(description="per HIT", ordering="assignments_per_hit")
    def per_hit(self, obj: Campaign) -> int:
        return obj.assignments_per_hit

    @admin.display(description="approved · to review / needed")
    def progress(self, obj: Campaign) -> str:
        if obj.pk is None:
            return "—"
        p = progress_of(obj)
        return f"{p['approved']} · {p['submitted']} / {p['needed']}"

    @admin.display(description="HITs and review")
    def tools(self, obj: Campaign) -> str:
        if obj.pk is None:
            return "Save the campaign, then upload its HITs."
        images = (
            format_html(
                '<a href="{}">Upload images</a> · ',
                reverse("admin:hits_campaign_images", args=[obj.pk]),
            )
            if obj.kind == "outline"
            else ""
        )
        links = format_html(
            '<a href="{}">Upload HITs (CSV/JSON)</a> · <a href="{}">{} HITs</a> · '
            '<a href="{}">Review submitted work</a>',
            reverse("admin:hits_campaign_upload", args=[obj.pk]),
            reverse("admin:hits_hit_changelist") + f"?campaign__id__exact={obj.pk}",
            obj.hits.count(),
            reverse("admin:hits_assignment_changelist")
            + f"?campaign={obj.pk}&status__exact=submitted",
        )
        return format_html("{}{}", images, links)

    # -- state actions ----------------------------------------------------------------

    def _transition(self, request, queryset, service, verb: str) -> None:
        done, unchanged, problems = 0, [], []
        for campaign in queryset:
            try:
                if service(campaign=campaign):
                    done += 1
                else:
                    campaign.refresh_from_db(fields=["status"])
                    unchanged.append(f"“{campaign.title}” is {campaign.status}")
            except CampaignStateError as exc:
                problems.append(str(exc))
        if done or not (unchanged or problems):
            self.message_user(request, f"{verb} {done} campaign(s).", messages.SUCCESS)
        for reason in unchanged:
            self.message_user(request, f"Not {verb.lower()}: {reason}.", messages.WARNING)
        for problem in problems:
            self.message_user(request, f"Not {verb.lower()}: {problem}.", messages.ERROR)

    @admin.action(description="Publish (or resume) selected campaigns", permissions=["change"])
    def publish(self, request, queryset) -> None:
        self._transition(request, queryset, campaign_publish, "Published")

    @admin.action(description="Pause selected campaigns", permissions=["change"])
    def pause(self, request, queryset) -> None:
        self._transition(request, queryset, campaign_pause, "Paused")

    @admin.action(description="Finish selected campaigns (for good)", permissions=["change"])
    def finish(self, request, queryset) -> None:
        self._transition(request, queryset, campaign_finish, "Finished")

    @admin.action(description="Export results as CSV")
    def export_results_csv(self, request, queryset) -> HttpResponse:
        return export_csv(Assignment.objects.filter(hit__campaign__in=queryset))

    @admin.action(description="Export results as JSON")
    def export_results_json(self, request, queryset) -> HttpResponse:
        return export_json(Assignment.objects.filter(hit__campaign__in=queryset))

    @admin.action(description="Export approved demonstrations (build) as CSV")
    def export_demonstrations_csv(self, request, queryset) -> HttpResponse:
        demos = demonstrations(campaign_ids=list(queryset.values_list("pk", flat=True)))
        return download(demonstrations_csv(demos), "demonstrations", "csv", "text/csv")

    @admin.action(description="Export approved demonstrations (build) as JSON")
    def export_demonstrations_json(self, request, queryset) -> HttpResponse:
        demos = demonstrations(campaign_ids=list(queryset.values_list("pk", flat=True)))
        return download(demonstrations_json(demos), "demonstrations", "json", "application/json")

    @admin.action(description="Export the outline consensus as COCO (one campaign)")
    def export_coco(self, request, queryset) -> HttpResponse | None:
        return admin_kinds.export_coco(self, request, queryset)

    # -- bulk upload ------------------------------------------------------------------

    def images_view(self, request: HttpRequest, campaign_id: int) -> HttpResponse:
        return admin_kinds.image_upload_view(self, request, campaign_id)

    def get_urls(self):
        return [
            path(
                "<int:campaign_id>/upload/",
                self.admin_site.admin_view(self.upload_view),
                name="hits_campaign_upload",
            ),
            path(
                "<int:campaign_id>/images/",
                self.admin_site.admin_view(self.images_view),
                name="hits_campaign_images",
            ),
            *super().get_urls(),
        ]

    def upload_view(self, request: HttpRequest, campaign_id: int) -> HttpResponse:
        campaign = get_object_or_404(self.get_queryset(request), pk=campaign_id)
        if not self.has_change_permission(request, campaign):
            return redirect("admin:index")
        form = HitUploadForm(request.POST or None, request.FILES or None)
        errors: list[str] = []
        if request.method == "POST" and form.is_valid():
            upload = form.cleaned_data["file"]
            try:
                items = parse_upload(
                    name=upload.name, data=upload.read(), all_gold=form.cleaned_data["all_gold"]
                )
                created = hits_add(campaign=campaign, items=items, label="row", first_index=1)
            except UploadError as exc:
                errors = [str(exc)]
            except KindValidationError as exc:
                errors = [f"{field}: {message}" for field, message in exc.errors.items()]
            except CampaignStateError as exc:
                errors = [str(exc)]
            else:
                gold = sum(h.is_gold for h in created)
                self.message_user(
                    request,
                    f"Uploaded {len(created)} HIT(s) to “{campaign.title}”"
                    + (f", {gold} of them gold" if gold else "")
                    + ".",
                    messages.SUCCESS,
                )
                return redirect("admin:hits_campaign_change", campaign.pk)
        context = {
            **self.admin_site.each_context(request),
            "opts": self.model._meta,
            "title": f"Upload HITs to “{campaign.title}”",
            "campaign": campaign,
            "form": form,
            "errors": errors,
            "kind": get_kind(campaign.kind),
        }
        return TemplateResponse(request, "hits/admin/upload.html", context)


@admin.register(HIT)
class HITAdmin(TenantAdminMixin, admin.ModelAdmin):
    """HITs are created by upload or the API; here they can be looked at and counted."""

    list_display = (
        "id",
        "campaign",
        "is_gold",
        "payload_text",
        "assignment_counts",
        "mturk_hit_id",
    )
    list_filter = ("is_gold", "campaign__status")
    search_fields = ("campaign__title", "mturk_hit_id")
    readonly_fields = (
        "campaign",
        "payload",
        "is_gold",
        "gold_answer",
        "mturk_hit_id",
        "created_at",
        "consensus",
    )

    @admin.display(description="consensus (approved answers, or a supervisor's decision)")
    def consensus(self, obj: HIT) -> str:
        return admin_kinds.consensus_html(obj)

    def get_queryset(self, request):
        return (
            super()
            .get_queryset(request)
            .filter(owned_filter(request.user, "campaign__"))
            .select_related("campaign")
        )

    def has_add_permission(self, request) -> bool:
        return False

    def has_change_permission(self, request, obj=None) -> bool:
        return False

    @admin.display(description="payload")
    def payload_text(self, obj: HIT) -> str:
        text = json.dumps(obj.payload, ensure_ascii=False)
        return text if len(text) <= 80 else text[:77] + "..."

    @admin.display(description="assignments (live / all)")
    def assignment_counts(self, obj: HIT) -> str:
        statuses = list(obj.assignments.values_list("status", flat=True))
        live = sum(s not in ("returned", "expired") for s in statuses)
        return f"{live} / {len(statuses)}"


class QualificationQuestionInline(TenantInlineMixin, admin.StackedInline):
    model = QualificationQuestion
    form = QualificationQuestionForm
    extra = 1
    fields = ("order", "text", "choices", "correct_choice")


@admin.register(QualificationType)
class QualificationTypeAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = ("name", "pass_mark", "retake_delay", "is_active", "question_count", "passed")
    list_filter = ("is_active",)
    search_fields = ("name",)
    fields = ("name", "description", "pass_mark", "retake_delay", "is_active")
    inlines = [QualificationQuestionInline]

    def get_queryset(self, request):
        return super().get_queryset(request).filter(owned_filter(request.user))

    def save_model(self, request, obj: QualificationType, form, change: bool) -> None:
        if not change and obj.owner_user_id is None and obj.owner_client_id is None:
            obj.owner_user = request.user
        super().save_model(request, obj, form, change)

    @admin.display(description="questions")
    def question_count(self, obj: QualificationType) -> int:
        return obj.questions.count()

    @admin.display(description="workers passed")
    def passed(self, obj: QualificationType) -> int:
        return obj.scores.filter(passed=True).count()


@admin.register(QualificationScore)
class QualificationScoreAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = ("worker", "qualification_type", "score", "passed", "attempts", "taken_at")
    list_filter = ("passed", "qualification_type")
    search_fields = ("worker__username",)
    fields = ("qualification_type", "worker", "score", "passed", "attempts", "taken_at")
    readonly_fields = ("passed", "attempts", "taken_at")
    autocomplete_fields = ()
    raw_id_fields = ("worker",)

    def get_queryset(self, request):
        return (
            super()
            .get_queryset(request)
            .filter(owned_filter(request.user, "qualification_type__"))
            .select_related("worker", "qualification_type")
        )

    def formfield_for_foreignkey(self, db_field, request, **kwargs):
        if db_field.name == "qualification_type":
            kwargs["queryset"] = QualificationType.objects.filter(owned_filter(request.user))
        return super().formfield_for_foreignkey(db_field, request, **kwargs)

    def save_model(self, request, obj: QualificationScore, form, change: bool) -> None:
        """A requester grants a score by hand; 'passed' follows the pass mark."""
        granted = qualification_score_grant(
            qualification_type=obj.qualification_type, worker=obj.worker, score=obj.score
        )
        obj.pk, obj.passed, obj.taken_at = granted.pk, granted.passed, granted.taken_at


@admin.register(WorkerBlock)
class WorkerBlockAdmin(TenantAdminMixin, admin.ModelAdmin):
    """Blocks made by the requester or their robots; deleting one unblocks the worker."""

    list_display = ("worker", "requester", "reason", "created_at")
    search_fields = ("worker__username", "reason")
    readonly_fields = ("worker", "requester_user", "requester_client", "reason", "created_at")

    def get_queryset(self, request):
        qs = (
            super()
            .get_queryset(request)
            .select_related("worker", "requester_user", "requester_client")
        )
        if request.user.is_superuser:
            return qs
        return qs.filter(Q(requester_user=request.user) | Q(requester_client__owner=request.user))

    def has_add_permission(self, request) -> bool:
        return False  # block from the assignment review (action "Block the workers")

    @admin.display(description="blocked by")
    def requester(self, obj: WorkerBlock) -> str:
        if obj.platform_wide:
            return "the whole platform (platform admin)"
        return (
            f"robot {obj.requester_client}" if obj.requester_client_id else str(obj.requester_user)
        )


@admin.register(LedgerEntry)
class LedgerEntryAdmin(TenantAdminMixin, admin.ModelAdmin):
    """What the platform owes workers for the requester's campaigns (read-only)."""

    list_display = ("created", "worker", "kind", "amount", "campaign", "assignment_id", "reason")
    list_filter = ("kind",)
    search_fields = ("worker__username", "reason")
    date_hierarchy = "created"

    def get_queryset(self, request):
        return (
            super()
            .get_queryset(request)
            .filter(owned_filter(request.user, "campaign__"))
            .select_related("worker", "campaign")
        )

    def has_add_permission(self, request) -> bool:
        return False

    def has_change_permission(self, request, obj=None) -> bool:
        return False

    def has_delete_permission(self, request, obj=None) -> bool:
        return False


# The review of assignments registers itself.
from . import admin_kinds, admin_review  # noqa: E402,F401
