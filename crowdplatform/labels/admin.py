"""The requester's workplace for the label system.

Attribute groups with their attributes; labels with filters, a confidence bar, the per-attribute counts and the
match history; platform ground truth added through the same service the API uses;
the live ``c_m`` estimates.
"""

from __future__ import annotations

from django import forms
from django.contrib import admin, messages
from django.core.exceptions import ValidationError
from django.db.models import Count, Q
from django.utils.html import format_html, format_html_join

from crowdplatform.core.tenancy import TenantAdminMixin, TenantInlineMixin
from crowdplatform.labels import services
from crowdplatform.labels.models import (
    Attribute,
    AttributeGroup,
    Label,
    LabelAttributeCount,
    Match,
    RateEstimate,
)
from crowdplatform.media.admin import thumbnail_html as _thumbnail


class GroupOwnerFilter(admin.SimpleListFilter):
    title = "owner"
    parameter_name = "kind"

    def lookups(self, request, model_admin):
        return [("platform", "platform"), ("client", "a robot client")]

    def queryset(self, request, queryset):
        if self.value() == "platform":
            return queryset.filter(owner__isnull=True)
        if self.value() == "client":
            return queryset.filter(owner__isnull=False)
        return queryset


class AttributeInline(TenantInlineMixin, admin.TabularInline):
    model = Attribute
    extra = 1
    fields = ("name", "supercategory")


@admin.register(AttributeGroup)
class AttributeGroupAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = (
        "name",
        "owner_display",
        "attribute_count",
        "ground_truth",
        "open_requests",
        "min_matches",
        "accept_confidence",
        "aggregation",
    )
    list_filter = (GroupOwnerFilter,)
    search_fields = ("name", "owner__name")
    fields = (
        "name",
        "description",
        "owner",
        "min_matches",
        "accept_confidence",
        "aggregation",
        "created_at",
    )
    readonly_fields = ("created_at",)
    inlines = [AttributeInline]

    def get_queryset(self, request):
        return (
            super()
            .get_queryset(request)
            .select_related("owner")
            .annotate(
                n_attributes=Count("attributes", distinct=True),
                n_truth=Count("labels", filter=Q(labels__status__in=Label.KNOWN), distinct=True),
                n_open=Count(
                    "labels", filter=Q(labels__status=Label.Status.REQUEST), distinct=True
                ),
            )
        )

    @admin.display(description="owner", ordering="owner__name")
    def owner_display(self, obj: AttributeGroup) -> str:
        return obj.owner.name if obj.owner_id else "platform"

    @admin.display(description="attributes", ordering="n_attributes")
    def attribute_count(self, obj) -> int:
        return obj.n_attributes

    @admin.display(description="known labels", ordering="n_truth")
    def ground_truth(self, obj) -> int:
        return obj.n_truth

    @admin.display(description="open requests", ordering="n_open")
    def open_requests(self, obj) -> int:
        return obj.n_open


class LabelAttributeCountInline(TenantInlineMixin, admin.TabularInline):
    model = LabelAttributeCount
    extra = 0
    fields = ("attribute", "count")
    readonly_fields = fields
    can_delete = False
    verbose_name_plural = "matches per attribute"

    def has_add_permission(self, request, obj=None) -> bool:
        return False


class MatchInline(TenantInlineMixin, admin.TabularInline):
    model = Match
    extra = 0
    fields = ("created_at", "attribute", "player", "weight", "session_ref", "dedupe_key")
    readonly_fields = fields
    ordering = ("-created_at", "-id")
    can_delete = False
    show_change_link = False
    verbose_name_plural = "match history"

    def has_add_permission(self, request, obj=None) -> bool:
        return False

    def get_queryset(self, request):
        return super().get_queryset(request).select_related("attribute", "player")


class GroundTruthForm(forms.ModelForm):
    """Platform ground truth: a known attribute on a box of a stored image."""

    class Meta:
        model = Label
        fields = ["group", "attribute", "image", "bbox_x", "bbox_y", "bbox_w", "bbox_h"]

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.fields["group"].queryset = AttributeGroup.objects.filter(owner__isnull=True)
        self.fields["attribute"].required = True

    def clean(self):
        data = super().clean()
        group, attribute, image = data.get("group"), data.get("attribute"), data.get("image")
        if group and attribute and attribute.group_id != group.pk:
            self.add_error("attribute", "Choose an attribute of the group.")
        box = [data.get(k) for k in ("bbox_x", "bbox_y", "bbox_w", "bbox_h")]
        if image and None not in box:
            try:
                services.bbox_check(box, image.width, image.height)
            except ValidationError as exc:
                self.add_error("bbox_w", exc.message_dict["bbox"][0])
        return data


@admin.register(Label)
class LabelAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = (
        "id",
        "picture",
        "group",
        "status",
        "attribute",
        "confidence_bar",
        "progress",
        "owner",
        "created_at",
    )
    list_filter = ("status", "group", ("owner", admin.RelatedOnlyFieldListFilter))
    search_fields = ("=id", "owner__name", "attribute__name")
    list_select_related = ("group", "attribute", "owner", "image")
    raw_id_fields = ("image",)
    actions = ["withdraw", "confirm"]
    readonly_fields = (
        "picture_large",
        "group",
        "image",
        "status",
        "attribute",
        "confidence_bar",
        "decision_display",
        "matches",
        "min_matches",
        "accept_confidence",
        "bbox_display",
        "hints",
        "owner",
        "callback_url",
        "created_at",
        "accepted_at",
        "confirmed_at",
        "withdrawn_at",
    )

    def get_form(self, request, obj=None, change=False, **kwargs):
        if obj is None:
            kwargs["form"] = GroundTruthForm
        return super().get_form(request, obj, change=change, **kwargs)

    def get_fields(self, request, obj=None):
        return GroundTruthForm.Meta.fields if obj is None else list(self.readonly_fields)

    def get_readonly_fields(self, request, obj=None):
        return () if obj is None else self.readonly_fields

    def get_inlines(self, request, obj):
        return [] if obj is None else [LabelAttributeCountInline, MatchInline]

    def save_form(self, request, form, change):
        if change:
            return form.instance
        data = form.cleaned_data
        return services.ground_truth_create(
            group=data["group"],
            attribute=data["attribute"],
            image=data["image"],
            bbox=[data["bbox_x"], data["bbox_y"], data["bbox_w"], data["bbox_h"]],
        )  # written by the service; save_model has nothing left to do

    def save_model(self, request, obj, form, change):
        pass

    def save_related(self, request, form, formsets, change):
        pass

    @admin.display(description="image")
    def picture(self, obj: Label) -> str:
        return _thumbnail(obj.image, obj.bbox)

    @admin.display(description="image")
    def picture_large(self, obj: Label) -> str:
        return _thumbnail(obj.image, obj.bbox, height=240)

    @admin.display(description="confidence", ordering="confidence")
    def confidence_bar(self, obj: Label) -> str:
        share = max(0.0, min(1.0, obj.confidence))
        colour = "#2a2" if obj.status in Label.KNOWN else "#48c"
        return format_html(
            '<span title="{}" style="display:inline-block;width:80px;height:10px;'
            'background:#ddd;border-radius:3px;overflow:hidden;vertical-align:middle">'
            '<span style="display:block;height:100%;width:{}%;background:{}"></span></span> {}',
            f"{share:.3f}",
            round(100 * share, 1),
            colour,
            f"{100 * share:.0f} %",
        )

    @admin.display(description="decision")
    def decision_display(self, obj: Label) -> str:
        """The rule that decided the label and its evidence (players, weights, posterior)."""
        data = obj.decision or {}
        if not data:
            return "—"
        rows = format_html_join(
            "",
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            (
                (e.get("player"), e.get("attribute"), e.get("weight"), e.get("reliability"))
                for e in data.get("evidence", [])
            ),
        )
        posterior = ", ".join(f"{k}: {v:.4f}" for k, v in data.get("posterior", {}).items())
        return format_html(
            "<p>rule <b>{}</b>, acceptance <b>{}</b>: {} ({} players, {} matches counted, "
            "{} not counted: probation)</p><p>posterior {}</p>"
            "<table><tr><th>player</th><th>attribute</th><th>weight</th>"
            "<th>reliability</th></tr>{}</table>",
            data.get("rule"),
            data.get("acceptance"),
            data.get("reason"),
            data.get("players"),
            data.get("matches"),
            len(data.get("not_counted", [])),
            posterior,
            rows,
        )

    @admin.display(description="matches / min", ordering="matches")
    def progress(self, obj: Label) -> str:
        if obj.status == Label.Status.GROUND_TRUTH:
            return "—"
        return f"{obj.matches} / {obj.min_matches}"

    @admin.display(description="bounding box [x, y, w, h]")
    def bbox_display(self, obj: Label) -> str:
        return str(obj.bbox)

    def has_delete_permission(self, request, obj=None) -> bool:
        """Only platform ground truth may be deleted; requests are withdrawn instead."""
        if obj is not None and (obj.status != Label.Status.GROUND_TRUTH or obj.owner_id):
            return False
        return super().has_delete_permission(request, obj)

    def get_actions(self, request):
        actions = super().get_actions(request)
        actions.pop("delete_selected", None)
        return actions

    @admin.action(description="Withdraw the selected open requests", permissions=["change"])
    def withdraw(self, request, queryset) -> None:
        done = 0
        for label in queryset.filter(status=Label.Status.REQUEST):
            services.label_withdraw(label=label)
            done += 1
        self.message_user(request, f"{done} request(s) withdrawn.", messages.SUCCESS)

    @admin.action(
        description="Confirm the selected accepted labels (games may then show them as known)",
        permissions=["change"],
    )
    def confirm(self, request, queryset) -> None:
        done = 0
        for label in queryset.filter(status=Label.Status.ACCEPTED, confirmed_at__isnull=True):
            services.label_confirm(label=label)
            done += 1
        self.message_user(request, f"{done} label(s) confirmed.", messages.SUCCESS)


@admin.register(RateEstimate)
class RateEstimateAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = ("computed_at", "c_m", "se", "sd", "windows", "matches", "exposure")
    readonly_fields = list_display

    def has_add_permission(self, request) -> bool:
        return False
