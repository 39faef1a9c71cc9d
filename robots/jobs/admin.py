"""Robot jobs in the requester's workplace: what each robot was asked to do, how far it
got and its outcome; a requester may dispatch a job to one of their robots and cancel
unfinished ones."""

from __future__ import annotations

import json

from django import forms
from django.contrib import admin, messages
from django.utils.html import format_html

from crowdplatform.core.errors import InvalidInput
from crowdplatform.core.tenancy import TenantAdminMixin
from robots.jobs.models import RobotJob
from robots.jobs.services import job_cancel, job_create, json_object_check


def _short(value, limit: int = 60) -> str:
    if value in (None, {}, ""):
        return "—"
    text = json.dumps(value, separators=(", ", ": "), sort_keys=True)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _pretty(value) -> str:
    if value is None:
        return "—"
    return format_html("<pre>{}</pre>", json.dumps(value, indent=2, sort_keys=True))


class RobotJobAddForm(forms.ModelForm):
    key = forms.CharField(
        max_length=100,
        required=False,
        help_text="Leave empty for a new job; a key already used for this robot is refused.",
    )

    class Meta:
        model = RobotJob
        fields = ("client", "kind", "key", "payload")

    def validate_unique(self) -> None:  # a reused key is checked in clean()
        return None

    def clean(self):
        data = super().clean()
        try:
            json_object_check(data.get("payload"), field="payload")
        except InvalidInput as exc:
            self.add_error("payload", exc.detail)
        client, key = data.get("client"), data.get("key")
        if client is not None and key and RobotJob.objects.filter(client=client, key=key).exists():
            self.add_error("key", "This robot has a job with this key already.")
        return data


@admin.register(RobotJob)
class RobotJobAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = (
        "id",
        "client",
        "kind",
        "status",
        "attempts",
        "short_progress",
        "short_outcome",
        "created_at",
        "finished_at",
    )
    list_filter = ("status", "kind")
    search_fields = ("=key", "source", "client__name")
    list_select_related = ("client",)
    ordering = ("-created_at", "-id")
    readonly_fields = (
        "client",
        "kind",
        "key",
        "source",
        "payload_json",
        "status",
        "claim_id",
        "claimed_by",
        "attempts",
        "lease_seconds",
        "lease_until",
        "progress_json",
        "outcome_json",
        "created_at",
        "claimed_at",
        "started_at",
        "finished_at",
    )
    exclude = ("payload", "progress", "outcome")
    actions = ["cancel"]

    def get_form(self, request, obj=None, change=False, **kwargs):
        if obj is None:
            kwargs["form"] = RobotJobAddForm
            kwargs["fields"] = RobotJobAddForm.Meta.fields
            kwargs["exclude"] = None
        return super().get_form(request, obj, change=change, **kwargs)

    def get_readonly_fields(self, request, obj=None):
        return self.readonly_fields if obj is not None else ()

    def get_exclude(self, request, obj=None):
        return self.exclude if obj is not None else ()

    def get_fields(self, request, obj=None):
        if obj is None:
            return RobotJobAddForm.Meta.fields
        return self.readonly_fields

    def save_model(self, request, obj: RobotJob, form, change: bool) -> None:
        if change:
            return  # nothing is edited in place; progress and outcomes come from the robot
        job, _ = job_create(
            client=obj.client,
            kind=obj.kind,
            payload=obj.payload,
            key=form.cleaned_data.get("key") or None,
            source="admin",
        )
        obj.pk = job.pk

    @admin.display(description="progress")
    def short_progress(self, obj: RobotJob) -> str:
        return _short(obj.progress)

    @admin.display(description="outcome")
    def short_outcome(self, obj: RobotJob) -> str:
        return _short(obj.outcome)

    @admin.display(description="payload")
    def payload_json(self, obj: RobotJob) -> str:
        return _pretty(obj.payload)

    @admin.display(description="progress")
    def progress_json(self, obj: RobotJob) -> str:
        return _pretty(obj.progress)

    @admin.display(description="outcome")
    def outcome_json(self, obj: RobotJob) -> str:
        return _pretty(obj.outcome)

    @admin.action(description="Cancel the selected jobs", permissions=["change"])
    def cancel(self, request, queryset) -> None:
        n = sum(job_cancel(job=job) for job in queryset.exclude(status__in=RobotJob.FINISHED))
        self.message_user(request, f"{n} job(s) cancelled.", messages.SUCCESS)
