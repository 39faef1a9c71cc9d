"""Images in the requester's workplace: thumbnails, uploads verified like the API's."""

from __future__ import annotations

from django import forms
from django.contrib import admin
from django.core.exceptions import ValidationError
from django.utils.html import format_html

from crowdplatform.core.tenancy import TenantAdminMixin
from crowdplatform.media import services
from crowdplatform.media.images import ImageRejected, image_verify
from crowdplatform.media.models import Image
from crowdplatform.media.signing import signed_url


def thumbnail_html(image: Image | None, bbox: list[int] | None = None, height: int = 56) -> str:
    if image is None or not image.file:
        return "—"
    width = round(height * image.width / image.height)
    box = ""
    if bbox is not None:
        x, y, w, h = bbox
        box = format_html(
            '<span style="position:absolute;left:{}%;top:{}%;width:{}%;height:{}%;'
            'border:2px solid #e11;box-sizing:border-box"></span>',
            round(100 * x / image.width, 2),
            round(100 * y / image.height, 2),
            round(100 * w / image.width, 2),
            round(100 * h / image.height, 2),
        )
    return format_html(
        '<span style="position:relative;display:inline-block;width:{}px;height:{}px">'
        '<img src="{}" alt="" style="width:100%;height:100%;object-fit:fill">{}</span>',
        width,
        height,
        signed_url(image.file.name),
        box,
    )


class ImageUploadForm(forms.ModelForm):
    upload = forms.FileField(help_text="PNG, JPEG or WebP; stored once per SHA-256.")

    class Meta:
        model = Image
        fields: list[str] = []

    def clean_upload(self):
        try:
            return image_verify(self.cleaned_data["upload"])
        except ImageRejected as exc:
            raise ValidationError(str(exc)) from exc


@admin.register(Image)
class ImageAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = ("thumbnail", "short_sha", "size", "format", "size_bytes", "created_at")
    list_filter = ("format",)
    search_fields = ("sha256",)
    readonly_fields = (
        "preview",
        "sha256",
        "format",
        "width",
        "height",
        "size_bytes",
        "file",
        "created_at",
    )

    def get_form(self, request, obj=None, change=False, **kwargs):
        if obj is None:
            kwargs["form"] = ImageUploadForm
        return super().get_form(request, obj, change=change, **kwargs)

    def get_fields(self, request, obj=None):
        return ["upload"] if obj is None else list(self.readonly_fields)

    def get_readonly_fields(self, request, obj=None):
        return () if obj is None else self.readonly_fields

    def save_form(self, request, form, change):
        if change:
            return form.instance
        stored, _ = services.image_store(upload=form.cleaned_data["upload"], client=None)
        return stored  # written by the service; save_model has nothing left to do

    def save_model(self, request, obj, form, change):
        pass

    def save_related(self, request, form, formsets, change):
        pass

    @admin.display(description="image")
    def thumbnail(self, obj: Image) -> str:
        return thumbnail_html(obj)

    @admin.display(description="preview")
    def preview(self, obj: Image) -> str:
        return thumbnail_html(obj, height=240)

    @admin.display(description="sha256", ordering="sha256")
    def short_sha(self, obj: Image) -> str:
        return obj.sha256[:12]

    @admin.display(description="pixels")
    def size(self, obj: Image) -> str:
        return f"{obj.width}×{obj.height}"
