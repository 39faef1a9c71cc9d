"""Image uploads: verification with Pillow, content-addressed storage.

Every picture the platform accepts goes through :func:`image_verify` before anything is
stored:

* the byte size is checked first (``MEDIA_MAX_IMAGE_BYTES``, default 10 MiB);
* Pillow identifies the format from the bytes, never from the file name or the declared
  content type; only PNG, JPEG and WebP are accepted;
* the pixel count from the header is checked *before* decoding
  (``MEDIA_MAX_IMAGE_PIXELS``, default 40 megapixels, and each side at most
  ``MEDIA_MAX_IMAGE_SIDE``, default 12 000), so a decompression bomb is refused
  without being expanded; Pillow's own ``DecompressionBombWarning`` is turned into an
  error too;
* the whole image is then decoded (``Image.load()``), which refuses truncated or
  corrupt files (``ImageFile.LOAD_TRUNCATED_IMAGES`` is never set here).

Failures raise :class:`ImageRejected`; the API turns it into a 400 naming the field the
file came in (``file`` or ``image``). Accepted bytes are hashed (SHA-256) and stored
under ``MEDIA_ROOT`` through Django's default storage at
``tilegame/images/<sha[:2]>/<sha>.<ext>``: the same bytes are stored once.
"""

from __future__ import annotations

import hashlib
import io
import warnings
from dataclasses import dataclass

from django.conf import settings
from django.core.files.base import ContentFile
from django.core.files.storage import default_storage
from PIL import Image as PILImage
from PIL import UnidentifiedImageError

ALLOWED_FORMATS = {"PNG": "png", "JPEG": "jpg", "WEBP": "webp"}
DEFAULT_MAX_BYTES = 10 * 1024 * 1024
DEFAULT_MAX_PIXELS = 40_000_000
DEFAULT_MAX_SIDE = 12_000


class ImageRejected(ValueError):
    """An upload that is not an acceptable image; the message says why."""


def max_bytes() -> int:
    return int(settings.MEDIA_MAX_IMAGE_BYTES)


def max_pixels() -> int:
    return int(settings.MEDIA_MAX_IMAGE_PIXELS)


def max_side() -> int:
    return int(settings.MEDIA_MAX_IMAGE_SIDE)


@dataclass(frozen=True)
class VerifiedImage:
    """Bytes that passed :func:`image_verify`, with what the database stores about them."""

    data: bytes
    sha256: str
    format: str
    width: int
    height: int

    @property
    def extension(self) -> str:
        return ALLOWED_FORMATS[self.format]

    @property
    def storage_name(self) -> str:
        return f"tilegame/images/{self.sha256[:2]}/{self.sha256}.{self.extension}"


def _read_limited(upload) -> bytes:
    """All bytes of an uploaded file (or bytes), refusing more than ``max_bytes()``."""
    if isinstance(upload, bytes | bytearray):
        data = bytes(upload)
    else:
        limit = max_bytes()
        size = getattr(upload, "size", None)
        if size is not None and size > limit:
            raise ImageRejected(f"The file is larger than {limit} bytes.")
        if hasattr(upload, "seek"):
            upload.seek(0)
        data = upload.read(limit + 1)
    if len(data) > max_bytes():
        raise ImageRejected(f"The file is larger than {max_bytes()} bytes.")
    if not data:
        raise ImageRejected("The file is empty.")
    return data


def image_verify(upload) -> VerifiedImage:
    """Check that ``upload`` (an uploaded file or bytes) is a safe PNG, JPEG or WebP image.

    Raises
    ------
    ImageRejected
        With a message fit for the API client.
    """
    data = _read_limited(upload)
    limit = max_pixels()
    with warnings.catch_warnings():
        warnings.simplefilter("error", PILImage.DecompressionBombWarning)
        try:
            with PILImage.open(io.BytesIO(data), formats=list(ALLOWED_FORMATS)) as img:
                fmt = img.format
                width, height = img.size
                if fmt not in ALLOWED_FORMATS:
                    raise ImageRejected("Only PNG, JPEG and WebP images are accepted.")
                if width <= 0 or height <= 0:
                    raise ImageRejected("The image has no pixels.")
                if width > max_side() or height > max_side() or width * height > limit:
                    raise ImageRejected(
                        f"The image is too large ({width}×{height} pixels; at most {limit} "
                        f"pixels and {max_side()} per side)."
                    )
                img.load()  # decodes everything: truncated or corrupt data fails here
        except ImageRejected:
            raise
        except UnidentifiedImageError as exc:
            raise ImageRejected(
                "The file is not an image Pillow can read as PNG, JPEG or WebP."
            ) from exc
        except (PILImage.DecompressionBombError, PILImage.DecompressionBombWarning) as exc:
            raise ImageRejected("The image is too large (decompression bomb guard).") from exc
        except (OSError, SyntaxError, ValueError, EOFError) as exc:
            raise ImageRejected(f"The image is truncated or corrupt ({exc}).") from exc
    return VerifiedImage(
        data=data,
        sha256=hashlib.sha256(data).hexdigest(),
        format=fmt,
        width=width,
        height=height,
    )


def image_bytes_store(verified: VerifiedImage) -> str:
    """Store the bytes under their content address; return the storage name.

    Content addressing makes this idempotent: when the name exists it holds the same
    bytes (the name is the SHA-256), so nothing is written again.
    """
    name = verified.storage_name
    if default_storage.exists(name):
        return name
    saved = default_storage.save(name, ContentFile(verified.data))
    return saved
