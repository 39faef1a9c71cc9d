"""Goal model versions in the requester's workplace: metrics, serving flag, training."""

from __future__ import annotations

from django.contrib import admin, messages
from django.db.models import BooleanField, Case, Value, When
from django.http import HttpResponseRedirect
from django.urls import path, reverse
from django.utils.html import format_html, format_html_join
from django.views.decorators.http import require_POST

from crowdplatform.core.tenancy import TenantAdminMixin
from robots.learning import selectors, services
from robots.learning.models import DifficultyModel, GoalModelVersion, ImitationRequest


def _pct(value) -> str:
    return "—" if value is None else f"{100 * value:.1f} %"


@admin.register(GoalModelVersion)
class GoalModelVersionAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = (
        "version",
        "status",
        "serving",
        "source",
        "training_size",
        "class_accuracy",
        "all_four_accuracy",
        "missing_accuracy",
        "campaigns",
        "trained_at",
    )
    list_filter = ("status", "source", "specified")
    ordering = ("-version",)
    exclude = ("parameters",)
    readonly_fields = (
        "version",
        "status",
        "source",
        "specified",
        "campaign_ids",
        "synthetic",
        "training_size",
        "metrics_table",
        "metrics",
        "error",
        "requested_by",
        "created_at",
        "trained_at",
    )
    actions = ["retrain"]

    def get_queryset(self, request):
        serving_id = selectors.serving_version_id()
        return (
            super()
            .get_queryset(request)
            .defer("parameters")
            .annotate(
                is_serving=Case(
                    When(pk=serving_id, then=Value(True)),
                    default=Value(False),
                    output_field=BooleanField(),
                )
            )
        )

    # ------------------------------------------------------------- columns
    def _held_out(self, obj: GoalModelVersion) -> dict:
        return (obj.metrics or {}).get("held_out") or {}

    @admin.display(boolean=True, description="serving")
    def serving(self, obj: GoalModelVersion) -> bool:
        return bool(getattr(obj, "is_serving", False))

    @admin.display(description="class (held out)")
    def class_accuracy(self, obj: GoalModelVersion) -> str:
        return _pct(self._held_out(obj).get("class"))

    @admin.display(description="all four parts")
    def all_four_accuracy(self, obj: GoalModelVersion) -> str:
        return _pct(self._held_out(obj).get("all_four"))

    @admin.display(description="missing part (mean)")
    def missing_accuracy(self, obj: GoalModelVersion) -> str:
        values = [v for v in (self._held_out(obj).get("missing") or {}).values() if v is not None]
        return _pct(sum(values) / len(values)) if values else "—"

    @admin.display(description="campaigns")
    def campaigns(self, obj: GoalModelVersion) -> str:
        if obj.source == GoalModelVersion.Source.SYNTHETIC:
            return "synthetic"
        return ", ".join(map(str, obj.campaign_ids)) if obj.campaign_ids else "all"

    @admin.display(description="held-out accuracy")
    def metrics_table(self, obj: GoalModelVersion) -> str:
        held = self._held_out(obj)
        if not held:
            return (obj.metrics or {}).get("note", "—")
        parts = held.get("parts") or {}
        missing = held.get("missing") or {}
        rows = format_html("<tr><th>class</th><td>{}</td><td></td></tr>", _pct(held.get("class")))
        for colour, value in parts.items():
            rows += format_html(
                "<tr><th>{}</th><td>{}</td><td>{}</td></tr>",
                colour,
                _pct(value),
                _pct(missing.get(colour)),
            )
        rows += format_html(
            "<tr><th>all four</th><td>{}</td><td></td></tr>", _pct(held.get("all_four"))
        )
        return format_html(
            "<table><tr><th></th><th>observed</th><th>missing</th></tr>{}</table>"
            "<p>train {} / test {} (seed {})</p>",
            rows,
            held.get("train"),
            held.get("test"),
            held.get("seed"),
        )

    # -------------------------------------------------------- permissions
    def has_add_permission(self, request) -> bool:
        return False  # versions are created by training

    def has_change_permission(self, request, obj=None) -> bool:
        return False

    def has_train_permission(self, request) -> bool:
        return request.user.has_perm("learning.add_goalmodelversion")

    def changelist_view(self, request, extra_context=None):
        extra = {"can_train": self.has_train_permission(request), **(extra_context or {})}
        return super().changelist_view(request, extra_context=extra)

    # ------------------------------------------------------------ training
    def get_urls(self):
        urls = [
            path(
                "train/",
                self.admin_site.admin_view(require_POST(self.train_view)),
                name="learning_goalmodelversion_train",
            )
        ]
        return urls + super().get_urls()

    def _request_training(self, request, **kwargs) -> GoalModelVersion:
        version = services.goal_model_training_request(requested_by=request.user, **kwargs)
        version.refresh_from_db(fields=["status", "error"])
        level = messages.ERROR if version.status == GoalModelVersion.Status.FAILED else None
        text = f"Goal model v{version.version}: {version.status}."
        if version.status == GoalModelVersion.Status.TRAINING:
            text = f"Goal model v{version.version} is training; until it is stored the newest ready version serves."
        if version.error:
            text += f" {version.error}"
        self.message_user(request, text, level or messages.SUCCESS)
        return version

    def train_view(self, request):
        if not self.has_train_permission(request):
            self.message_user(request, "You may not train goal models.", messages.ERROR)
        else:
            self._request_training(request)
        return HttpResponseRedirect(reverse("admin:learning_goalmodelversion_changelist"))

    @admin.action(
        description="Train a new version on the same data as the selected",
        permissions=["train"],
    )
    def retrain(self, request, queryset) -> None:
        for obj in queryset.order_by("version"):
            self._request_training(
                request,
                campaign_ids=obj.campaign_ids,
                source=obj.source,
                synthetic=obj.synthetic,
                specified=obj.specified,
            )


# ------------------------------------------------------------------ imitation requests
@admin.register(ImitationRequest)
class ImitationRequestAdmin(TenantAdminMixin, admin.ModelAdmin):
    """The seven steps of each user's request, read-only: the user moves it on from
    their page, the robot's work does the rest."""

    list_display = ("id", "class_name", "client", "owner", "status", "chosen", "created_at")
    list_filter = ("status", "builder", "chosen")
    search_fields = ("class_name",)
    readonly_fields = (
        "owner",
        "client",
        "status",
        "model",
        "class_name",
        "part_names",
        "distractors",
        "demos_per_class",
        "raters_per_hit",
        "practice_builds",
        "builder",
        "build_campaign",
        "rate_campaign",
        "goal_model",
        "difficulty_model",
        "candidates_drawn",
        "chosen",
        "job",
        "history",
        "error",
        "created_at",
        "updated_at",
    )
    exclude = ("grid", "inference", "candidates")

    @admin.display(description="the user's model")
    def model(self, obj: ImitationRequest) -> str:
        from hits.kinds.build import grid_html

        return grid_html(obj.grid)

    @admin.display(description="candidates")
    def candidates_drawn(self, obj: ImitationRequest) -> str:
        from hits.kinds.build import grid_html

        found = (obj.candidates or {}).get("candidates") or []
        if not found:
            return "—"
        return format_html_join(
            "",
            '<div style="display:inline-block;margin-right:1em;text-align:center">{}<br>{}</div>',
            ((grid_html(c["grid"]), c["score"]) for c in found),
        )

    def has_add_permission(self, request) -> bool:
        return False

    def has_change_permission(self, request, obj=None) -> bool:
        return False


@admin.register(DifficultyModel)
class DifficultyModelAdmin(TenantAdminMixin, admin.ModelAdmin):
    """Each robot's learned difficulty and how it did against the hand-set d."""

    list_display = ("client", "n_builds", "failure_rate", "wins", "created_at")
    list_filter = ("wins",)
    readonly_fields = ("client", "n_builds", "failure_rate", "comparison", "wins", "created_at")
    exclude = ("parameters",)

    def has_add_permission(self, request) -> bool:
        return False

    def has_change_permission(self, request, obj=None) -> bool:
        return False
