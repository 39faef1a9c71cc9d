"""Writes for images: verified, stored once per SHA-256, linked to the uploading client."""

from __future__ import annotations

from django.core.exceptions import ValidationError
from django.db import IntegrityError, transaction

from crowdplatform.accounts.models import RobotClient
from crowdplatform.media.images import ImageRejected, VerifiedImage, image_bytes_store, image_verify
from crowdplatform.media.models import Image, ImageUpload


def image_verified(upload, *, field: str = "file") -> VerifiedImage:
    """``upload`` (a file, bytes or :class:`VerifiedImage`) verified; ImageRejected if not."""
    if isinstance(upload, VerifiedImage):
        return upload
    return image_verify(upload)


def _verified(upload, field: str) -> VerifiedImage:
    try:
        return image_verified(upload, field=field)
    except ImageRejected as exc:
        raise ValidationError({field: [str(exc)]}) from exc


@transaction.atomic
def image_store(*, upload, client: RobotClient | None, field: str = "file") -> tuple[Image, bool]:
    """Store an upload (file, bytes or :class:`VerifiedImage`) once per SHA-256.

    Returns ``(image, created)``; ``created`` is true when the client had not uploaded
    these bytes before (for ``client=None``: when the image is new to the platform).
    """
    verified = _verified(upload, field)
    image = Image.objects.filter(sha256=verified.sha256).first()
    image_created = False
    if image is None:
        name = image_bytes_store(verified)
        try:
            with transaction.atomic():
                image = Image.objects.create(
                    sha256=verified.sha256,
                    file=name,
                    format=verified.format,
                    width=verified.width,
                    height=verified.height,
                    size_bytes=len(verified.data),
                )
            image_created = True
        except IntegrityError:  # the same bytes uploaded concurrently
            image = Image.objects.get(sha256=verified.sha256)
    if client is None:
        return image, image_created
    _, created = ImageUpload.objects.get_or_create(image=image, client=client)
    return image, created
