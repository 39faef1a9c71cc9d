"""Images: one row per content hash, and which robot clients uploaded each.

Used by the label system (label requests, ground truth) and by HIT kinds that show
images (outline, group). The file is stored once per SHA-256; a client may reference
only images it uploaded itself, so an identical upload by another client does not reveal
that the image exists.
"""

from __future__ import annotations

from django.db import models
from django.db.models import Q

from crowdplatform.accounts.models import RobotClient


def image_upload_to(instance: Image, filename: str) -> str:
    return f"tilegame/images/{instance.sha256[:2]}/{filename}"


class Image(models.Model):
    """An uploaded picture, stored once per SHA-256 (see ``crowdplatform.media.images``)."""

    class Format(models.TextChoices):
        PNG = "PNG", "PNG"
        JPEG = "JPEG", "JPEG"
        WEBP = "WEBP", "WebP"

    sha256 = models.CharField(max_length=64, unique=True, editable=False)
    file = models.FileField(upload_to=image_upload_to, max_length=255)
    format = models.CharField(max_length=4, choices=Format.choices)
    width = models.PositiveIntegerField()
    height = models.PositiveIntegerField()
    size_bytes = models.PositiveBigIntegerField()
    created_at = models.DateTimeField(auto_now_add=True)
    clients = models.ManyToManyField(
        RobotClient, through="ImageUpload", related_name="images", blank=True
    )

    class Meta:
        ordering = ["-created_at", "-id"]
        constraints = [
            models.CheckConstraint(
                condition=Q(width__gt=0, height__gt=0), name="media_image_size_positive"
            )
        ]

    def __str__(self) -> str:
        return f"{self.sha256[:12]} {self.width}×{self.height}"


class ImageUpload(models.Model):
    """That a robot client uploaded an image (and so may reference it by id)."""

    image = models.ForeignKey(Image, on_delete=models.CASCADE, related_name="uploads")
    client = models.ForeignKey(RobotClient, on_delete=models.CASCADE, related_name="image_uploads")
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        constraints = [
            models.UniqueConstraint(fields=["image", "client"], name="media_image_upload_unique")
        ]

    def __str__(self) -> str:
        return f"image {self.image_id} uploaded by {self.client}"
