"""The admin for the outline, group and grade kinds and for supervisors.

* *Upload images* on an outline campaign: many image files at once, each verified and
  stored by the images app (linked to one of the requester's robot clients, which makes
  them the requester's images) and posted as one HIT each;
* the *Export COCO* action: an outline campaign's consensus objects as a COCO instances
  document (RLE masks, categories from the names), :func:`hits.services.outline.
  outline_campaign_coco`;
* supervisor grants (a requester grants for their own campaigns, a platform admin
  platform-wide), the supervisors' decisions (read only), and pipelines (started here with
  a list of the requester's images, or by a robot through the API).
"""

from __future__ import annotations

import json
from typing import Any

from django import forms
from django.contrib import admin, messages
from django.contrib.auth import get_user_model
from django.core.exceptions import ValidationError
from django.db import transaction
from django.db.models import Q
from django.http import HttpRequest, HttpResponse
from django.shortcuts import get_object_or_404, redirect
from django.template.response import TemplateResponse
from django.utils.html import format_html

from crowdplatform.accounts.models import RobotClient
from crowdplatform.core.errors import ApplicationError, InvalidInput
from crowdplatform.core.tenancy import TenantAdminMixin
from crowdplatform.media.models import Image
from crowdplatform.media.services import image_store

from .exports import download
from .kinds import KindValidationError, get_kind
from .models import HIT, Adjudication, Assignment, Campaign, Pipeline, SupervisorGrant
from .services import CampaignStateError, HitItem, hits_add
from .services.outline import outline_campaign_coco
from .services.pipelines import pipeline_create
from .services.supervision import consensus_answer, supervisor_grant

MAX_FILES = 200


class MultipleFileInput(forms.ClearableFileInput):
    allow_multiple_selected = True


class MultipleFileField(forms.FileField):
    widget = MultipleFileInput

    def clean(self, data: Any, initial: Any = None) -> list[Any]:
        single = super().clean
        files = data if isinstance(data, list | tuple) else [data]
        files = [f for f in files if f]
        if not files:
            raise ValidationError("Choose at least one image.")
        if len(files) > MAX_FILES:
            raise ValidationError(f"At most {MAX_FILES} images at once.")
        return [single(f, initial) for f in files]


def _clients_of(user: Any):
    clients = RobotClient.objects.all()
    return clients if user.is_superuser else clients.filter(owner=user)


class ImageUploadForm(forms.Form):
    images = MultipleFileField(help_text="PNG, JPEG or WebP; each becomes one HIT.")
    client = forms.ModelChoiceField(
        queryset=RobotClient.objects.none(),
        required=False,
        help_text=(
            "The robot client the images are stored for (one of yours). A robot's campaign "
            "uses its own robot."
        ),
    )

    def __init__(self, *args: Any, user: Any, campaign: Campaign, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.campaign = campaign
        if campaign.owner_client_id:
            del self.fields["client"]
        else:
            self.fields["client"].queryset = _clients_of(user)
            self.fields["client"].required = True

    def owner_client(self) -> RobotClient:
        if self.campaign.owner_client_id:
            return self.campaign.owner_client
        return self.cleaned_data["client"]


def image_upload_view(model_admin, request: HttpRequest, campaign_id: int) -> HttpResponse:
    """Upload many images to an outline campaign, one HIT each, all or nothing."""
    campaign = get_object_or_404(model_admin.get_queryset(request), pk=campaign_id)
    if not model_admin.has_change_permission(request, campaign):
        return redirect("admin:index")
    if campaign.kind != "outline":
        model_admin.message_user(
            request, "Images are uploaded to outline campaigns only.", messages.ERROR
        )
        return redirect("admin:hits_campaign_change", campaign.pk)
    form = ImageUploadForm(
        request.POST or None, request.FILES or None, user=request.user, campaign=campaign
    )
    errors: list[str] = []
    if request.method == "POST" and form.is_valid():
        client = form.owner_client()
        try:
            with transaction.atomic():
                stored = []
                for i, upload in enumerate(form.cleaned_data["images"], start=1):
                    try:
                        image, _ = image_store(upload=upload, client=client)
                    except ValidationError as exc:
                        raise KindValidationError(
                            {f"image {i} ({upload.name})": "; ".join(exc.messages)}
                        ) from None
                    stored.append(image)
                created = hits_add(
                    campaign=campaign,
                    items=[HitItem(payload={"image_id": image.pk}) for image in stored],
                    label="image",
                    first_index=1,
                )
        except KindValidationError as exc:
            errors = [f"{field}: {message}" for field, message in exc.errors.items()]
        except CampaignStateError as exc:
            errors = [str(exc)]
        else:
            model_admin.message_user(
                request,
                f"Uploaded {len(created)} image(s) to “{campaign.title}”, one HIT each.",
                messages.SUCCESS,
            )
            return redirect("admin:hits_campaign_change", campaign.pk)
    context = {
        **model_admin.admin_site.each_context(request),
        "opts": model_admin.model._meta,
        "title": f"Upload images to “{campaign.title}”",
        "campaign": campaign,
        "form": form,
        "errors": errors,
        "kind": {"label": "Outline objects in an image", "name": "outline"},
        "what": "images",
    }
    return TemplateResponse(request, "hits/admin/upload.html", context)


def consensus_html(hit: HIT) -> str:
    """The HIT's consensus drawn by its kind: merged masks over the image (outline), the
    clusters as rows of crops (group), the rounded mean grades as bars (grade)."""
    decided = Adjudication.objects.filter(hit=hit).first()
    kind = get_kind(hit.campaign.kind)
    if decided is not None:
        if decided.answer is None:
            return format_html("<em>A supervisor rejected every answer: {}</em>", decided.reason)
        answer = decided.answer
    else:
        answers = list(
            Assignment.objects.filter(hit=hit, status=Assignment.Status.APPROVED)
            .order_by("submitted_at", "id")
            .values_list("answer", flat=True)
        )
        try:
            answer = consensus_answer(campaign=hit.campaign, hit=hit, answers=answers)
        except (KeyError, TypeError, ValueError):
            answer = None
        if answer is None:
            return "—"
    try:
        return format_html("{}", kind.render_answer(answer, hit.payload))
    except (KeyError, TypeError, ValueError):
        return "—"


def export_coco(model_admin, request: HttpRequest, queryset) -> HttpResponse | None:
    """The selected outline campaign's consensus as COCO (one campaign at a time)."""
    campaigns = list(queryset[:2])
    if len(campaigns) != 1 or campaigns[0].kind != "outline":
        model_admin.message_user(
            request, "Select exactly one outline campaign to export as COCO.", messages.ERROR
        )
        return None
    document = outline_campaign_coco(campaign=campaigns[0], segmentation="rle")
    return download(
        json.dumps(document, separators=(",", ":")),
        f"coco-campaign-{campaigns[0].pk}",
        "json",
        "application/json",
    )


# --------------------------------------------------------------------------- supervisors


class SupervisorGrantForm(forms.ModelForm):
    """Workers are named by username (requesters know workers by name and id, as on
    Mechanical Turk; they cannot browse the user table)."""

    username = forms.CharField(max_length=150, help_text="The worker's username.")

    class Meta:
        model = SupervisorGrant
        fields = ["note"]

    def clean_username(self) -> Any:
        name = self.cleaned_data["username"].strip()
        worker = get_user_model().objects.filter(username=name, is_active=True).first()
        if worker is None:
            raise ValidationError(f"No worker is called {name!r}.")
        return worker


@admin.register(SupervisorGrant)
class SupervisorGrantAdmin(TenantAdminMixin, admin.ModelAdmin):
    """A requester makes trusted workers supervisors of their campaigns; a platform admin's
    grant (no requester) covers every campaign."""

    form = SupervisorGrantForm
    list_display = ("worker", "scope", "note", "created_at")
    search_fields = ("worker__username", "note")
    fields = ("username", "note")

    def get_queryset(self, request):
        qs = super().get_queryset(request).select_related("worker", "requester_user")
        if request.user.is_superuser:
            return qs
        return qs.filter(Q(requester_user=request.user) | Q(requester_client__owner=request.user))

    def has_change_permission(self, request, obj=None) -> bool:
        return False if obj is not None else super().has_change_permission(request, obj)

    @admin.display(description="supervises")
    def scope(self, obj: SupervisorGrant) -> str:
        if obj.platform_wide:
            return "every campaign"
        return f"campaigns of {obj.requester_client or obj.requester_user}"

    def save_model(self, request, obj: SupervisorGrant, form, change: bool) -> None:
        requester = None if request.user.is_superuser else request.user
        grant, _ = supervisor_grant(
            worker=form.cleaned_data["username"],
            requester_user=requester,
            note=form.cleaned_data.get("note", ""),
        )
        for field in SupervisorGrant._meta.concrete_fields:
            setattr(obj, field.attname, getattr(grant, field.attname))
        obj._state.adding = False


@admin.register(Adjudication)
class AdjudicationAdmin(TenantAdminMixin, admin.ModelAdmin):
    """The supervisors' final decisions, with who and why (read only)."""

    list_display = ("hit", "campaign", "decision", "supervisor", "reason", "created_at")
    list_filter = ("decision",)
    readonly_fields = (
        "hit",
        "campaign",
        "supervisor",
        "decision",
        "assignment",
        "answer",
        "reason",
        "flag",
        "created_at",
    )

    def has_add_permission(self, request) -> bool:
        return False

    def has_change_permission(self, request, obj=None) -> bool:
        return False

    def has_delete_permission(self, request, obj=None) -> bool:
        return False


# --------------------------------------------------------------------------- pipelines


class PipelineStartForm(forms.ModelForm):
    images = forms.ModelMultipleChoiceField(
        queryset=Image.objects.none(),
        help_text="The images to outline (those your robot clients uploaded).",
    )
    min_size = forms.IntegerField(
        min_value=1,
        max_value=1000,
        initial=5,
        help_text="Clusters with fewer crops are dropped.",
    )
    assignments_per_hit = forms.IntegerField(min_value=1, max_value=50, initial=3)

    class Meta:
        model = Pipeline
        fields = ["title"]

    def __init__(self, *args: Any, user: Any = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        images = Image.objects.all()
        if user is not None and not user.is_superuser:
            images = images.filter(uploads__client__owner=user).distinct()
        self.fields["images"].queryset = images


@admin.register(Pipeline)
class PipelineAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = ("title", "stage", "status", "outline_campaign", "group_campaign", "created_at")
    list_filter = ("stage", "status")
    readonly_fields = (
        "stage",
        "status",
        "image_ids",
        "settings",
        "outline_campaign",
        "group_campaign",
        "crops",
        "clusters",
        "error",
        "created_at",
        "updated_at",
    )

    def get_queryset(self, request):
        qs = super().get_queryset(request)
        if request.user.is_superuser:
            return qs
        return qs.filter(Q(owner_user=request.user) | Q(owner_client__owner=request.user))

    def changeform_view(self, request, object_id=None, form_url="", extra_context=None):
        """A refused start (e.g. an image that is not the requester's) is rolled back and
        said in a message."""
        try:
            return super().changeform_view(request, object_id, form_url, extra_context)
        except ApplicationError as exc:
            self.message_user(request, f"Not started: {exc.detail}", messages.ERROR)
            return redirect(request.get_full_path())

    def get_form(self, request, obj=None, change=False, **kwargs):
        if obj is not None:
            return super().get_form(request, obj, change, **kwargs)
        user = request.user

        class Start(PipelineStartForm):
            def __init__(self, *args: Any, **kw: Any) -> None:
                super().__init__(*args, user=user, **kw)

        return Start

    def get_fields(self, request, obj=None):
        if obj is None:
            return ["title", "images", "min_size", "assignments_per_hit"]
        return ["title", *self.readonly_fields]

    def has_change_permission(self, request, obj=None) -> bool:
        return False if obj is not None else super().has_change_permission(request, obj)

    def save_model(self, request, obj: Pipeline, form, change: bool) -> None:
        try:
            made = pipeline_create(
                owner_user=request.user,
                title=form.cleaned_data["title"],
                image_ids=[i.pk for i in form.cleaned_data["images"]],
                group_config={"min_size": form.cleaned_data["min_size"]},
                outline={"assignments_per_hit": form.cleaned_data["assignments_per_hit"]},
                group={"assignments_per_hit": form.cleaned_data["assignments_per_hit"]},
            )
        except KindValidationError as exc:
            raise InvalidInput("; ".join(f"{k}: {v}" for k, v in exc.errors.items())) from exc
        for field in Pipeline._meta.concrete_fields:
            setattr(obj, field.attname, getattr(made, field.attname))
        obj._state.adding = False
