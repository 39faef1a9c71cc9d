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
file came in (``file`` or ``image``).

What is stored is never the uploaded bytes: :func:`image_reencode` decodes the picture,
applies its EXIF orientation (``ImageOps.exif_transpose``) and encodes the pixels again
in the same format. So

* the stored picture is upright: ``width``/``height``, every bounding box and every crop
  are in *display* coordinates, what a person sees in a photo viewer (a phone photo
  stored sideways with ``Orientation=6`` has its sides swapped);
* nothing but pixels survives: EXIF (GPS position, camera serial), XMP, ICC profiles,
  text chunks, and whatever was hidden after the end of the image or inside an
  ancillary chunk (a PNG that is also an HTML page or a ZIP archive, a JPEG with data
  appended) is gone; only PNG transparency is kept;
* JPEGs are encoded with the upload's own quantisation tables and chroma subsampling
  (about the quality it had, no visible second generation loss); WebP at quality 90
  (lossless when the upload was lossless); PNG losslessly.

Deduplication: ``sha256`` is the SHA-256 of the *stored* (re-encoded) bytes -- what a
client downloading the image can verify. Encoding is deterministic, so two uploads that
differ only in metadata or in a hidden payload give the same stored bytes and are stored
once. (The same upload re-encoded by another Pillow version may give other bytes and a
second copy; that costs space, never correctness.) The bytes live in Django's default
storage at ``tilegame/images/<sha[:2]>/<sha>.<ext>``.

Images stored before re-encoding existed keep their bytes, their recorded size and the
boxes drawn on them (all in the coordinates of the stored pixels, so crops stay right);
only new uploads are re-encoded.
"""

from __future__ import annotations

import hashlib
import io
import warnings
from dataclasses import dataclass
from typing import Any

from django.conf import settings
from django.core.files.base import ContentFile
from django.core.files.storage import default_storage
from PIL import Image as PILImage
from PIL import ImageOps, JpegImagePlugin, UnidentifiedImageError

ALLOWED_FORMATS = {"PNG": "png", "JPEG": "jpg", "WEBP": "webp"}
DEFAULT_MAX_BYTES = 10 * 1024 * 1024
DEFAULT_MAX_PIXELS = 40_000_000
DEFAULT_MAX_SIDE = 12_000
WEBP_QUALITY = 90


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
    """Re-encoded bytes of an upload that passed :func:`image_verify`, with what the
    database stores about them (``width``/``height`` in display coordinates)."""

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
                stored, width, height = image_reencode(img, data)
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
        data=stored,
        sha256=hashlib.sha256(stored).hexdigest(),
        format=fmt,
        width=width,
        height=height,
    )


def _webp_is_lossless(data: bytes) -> bool:
    """Whether a WebP file's image is VP8L (lossless): its RIFF chunks walked in order."""
    position = 12
    while position + 8 <= len(data):
        kind = data[position : position + 4]
        if kind in (b"VP8 ", b"VP8L"):
            return kind == b"VP8L"
        size = int.from_bytes(data[position + 4 : position + 8], "little")
        position += 8 + size + (size & 1)
    return False


def _save_options(img: PILImage.Image, data: bytes) -> dict[str, Any]:
    """How to encode ``img`` (as decoded from the upload ``data``) again in its format."""
    fmt = img.format
    if fmt == "JPEG":
        tables = getattr(img, "quantization", None)
        if not tables:
            return {"quality": 90}
        options: dict[str, Any] = {"qtables": tables}
        sampling = JpegImagePlugin.get_sampling(img)
        if sampling != -1:
            options["subsampling"] = sampling
        return options
    if fmt == "WEBP":
        return {"lossless": True} if _webp_is_lossless(data) else {"quality": WEBP_QUALITY}
    options = {}
    if "transparency" in img.info:
        options["transparency"] = img.info["transparency"]
    return options


def image_reencode(img: PILImage.Image, data: bytes) -> tuple[bytes, int, int]:
    """``img`` (decoded from the upload ``data``) turned upright by its EXIF orientation
    and encoded again in its format, nothing kept but the pixels (and PNG transparency).

    Returns ``(bytes, width, height)``, the size in display coordinates.
    """
    fmt = img.format
    if fmt not in ALLOWED_FORMATS:
        raise ImageRejected("Only PNG, JPEG and WebP images are accepted.")
    options = _save_options(img, data)
    upright = ImageOps.exif_transpose(img) or img
    # a fresh image: none of the upload's info (EXIF, XMP, ICC, text chunks) goes along
    clean = upright.copy()
    clean.info = {}
    out = io.BytesIO()
    clean.save(out, format=fmt, **options)
    width, height = clean.size
    return out.getvalue(), width, height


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
