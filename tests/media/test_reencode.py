"""Uploads are stored re-encoded: upright by their EXIF orientation, nothing but pixels.

A polyglot (a PNG that is also an HTML page or a ZIP archive, a JPEG with data after its
end) is stored without its payload; EXIF is gone; a phone photo stored sideways with
``Orientation=6`` is stored upright, its size and boxes in display coordinates, its crops
the right way up.
"""

from __future__ import annotations

import io
import struct
import zipfile
import zlib

import pytest
from django.core.files.base import ContentFile
from PIL import Image as PILImage

from crowdplatform.labels.models import Label
from crowdplatform.media.images import image_verify
from crowdplatform.media.models import Image
from tests.labels.factories import platform_group, png_bytes, upload_file
from tilegame.atlas import tile_fit

pytestmark = pytest.mark.django_db

HTML = b"<html><body><script>alert(document.cookie)</script></body></html>"


def _zip() -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as archive:
        archive.writestr("payload.txt", "hidden in an image")
    return out.getvalue()


def _chunk(kind: bytes, data: bytes) -> bytes:
    crc = zlib.crc32(kind + data) & 0xFFFFFFFF
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)


def _png_with_text_chunk(png: bytes, text: bytes) -> bytes:
    """``png`` with a tEXt chunk holding ``text`` right after IHDR (a valid PNG still)."""
    ihdr_end = 8 + 4 + 4 + 13 + 4
    return png[:ihdr_end] + _chunk(b"tEXt", b"Comment\x00" + text) + png[ihdr_end:]


@pytest.fixture
def group(db):
    return platform_group()


def _stored_bytes(settings, image: Image) -> bytes:
    return (settings.MEDIA_ROOT / image.file.name).read_bytes()


def _upload(robot_api, data: bytes, name: str = "photo.png"):
    response = robot_api.post(
        "/api/v1/images/", {"file": upload_file(data, name=name)}, format="multipart"
    )
    assert response.status_code in (200, 201), response.content
    return Image.objects.get(pk=response.json()["id"])


@pytest.mark.parametrize(
    ("label", "make"),
    [
        ("PNG+HTML appended", lambda png: png + HTML),
        ("PNG+ZIP appended", lambda png: png + _zip()),
        ("PNG with HTML in a tEXt chunk", lambda png: _png_with_text_chunk(png, HTML)),
        ("PNG with a ZIP in a tEXt chunk", lambda png: _png_with_text_chunk(png, _zip())),
    ],
)
def test_png_polyglots_are_stored_without_their_payload(robot_api, settings, label, make):
    clean = png_bytes(48, 32)
    polyglot = make(clean)
    assert PILImage.open(io.BytesIO(polyglot)).size == (48, 32)  # a valid image still
    image = _upload(robot_api, polyglot)
    stored = _stored_bytes(settings, image)
    assert b"<script>" not in stored and b"PK\x03\x04" not in stored, label
    assert not zipfile.is_zipfile(io.BytesIO(stored))
    assert stored.endswith(b"IEND\xaeB`\x82")  # nothing after the end of the image
    with PILImage.open(io.BytesIO(stored)) as back:
        assert back.format == "PNG" and back.size == (48, 32)
        assert "Comment" not in back.info
        assert (
            back.convert("RGB").tobytes()
            == PILImage.open(io.BytesIO(clean)).convert("RGB").tobytes()
        )
    # the same pixels with and without the payload are one image (sha256 of stored bytes)
    assert _upload(robot_api, clean).pk == image.pk
    assert Image.objects.count() == 1


def test_a_jpeg_with_data_appended_and_exif_is_stored_clean(robot_api, settings):
    exif = PILImage.Exif()
    exif[0x010F] = "SecretCam"  # Make
    exif[0x8825] = {2: (51.0, 30.0, 0.0)}  # a GPS position
    out = io.BytesIO()
    PILImage.new("RGB", (40, 30), (200, 30, 30)).save(out, format="JPEG", exif=exif)
    image = _upload(robot_api, out.getvalue() + HTML + _zip(), name="photo.jpg")
    stored = _stored_bytes(settings, image)
    assert b"SecretCam" not in stored and b"<script>" not in stored
    assert b"PK\x03\x04" not in stored and b"Exif\x00\x00" not in stored
    assert stored.endswith(b"\xff\xd9")  # ends at the JPEG's end-of-image marker
    with PILImage.open(io.BytesIO(stored)) as back:
        assert back.format == "JPEG" and not back.getexif()


def _sideways_photo() -> tuple[bytes, PILImage.Image]:
    """A JPEG stored sideways with Orientation=6, and the picture a viewer shows.

    Displayed it is 40 wide and 80 tall: the top half red, the bottom half blue.
    """
    display = PILImage.new("RGB", (40, 80), (0, 0, 255))
    display.paste((255, 0, 0), (0, 0, 40, 40))
    # Orientation 6 means "rotate 90° clockwise to display": store it turned the other way
    raw = display.transpose(PILImage.Transpose.ROTATE_90)
    assert raw.size == (80, 40)
    exif = PILImage.Exif()
    exif[0x0112] = 6
    out = io.BytesIO()
    raw.save(out, format="JPEG", exif=exif, quality=95)
    return out.getvalue(), display


def test_exif_orientation_is_applied_before_anything_is_measured_or_stored():
    data, display = _sideways_photo()
    verified = image_verify(data)
    assert (verified.width, verified.height) == display.size == (40, 80)
    with PILImage.open(io.BytesIO(verified.data)) as stored:
        assert stored.size == (40, 80) and not stored.getexif()
        assert _is_red(stored.convert("RGB").getpixel((20, 10)))
        assert _is_blue(stored.convert("RGB").getpixel((20, 70)))


def _is_red(rgb) -> bool:
    return rgb[0] > 200 and rgb[2] < 60


def _is_blue(rgb) -> bool:
    return rgb[2] > 200 and rgb[0] < 60


def test_a_box_in_display_coordinates_is_accepted_and_its_crop_is_upright(robot_api, group):
    data, _ = _sideways_photo()
    # the lower half as the person sees it: 40 x 40 from y = 40 (outside the raw 80 x 40
    # picture, whose height is only 40: refused before orientation was applied)
    response = robot_api.post(
        "/api/v1/label-requests/",
        {
            "attribute_group": "stiffness",
            "bbox": "[0, 40, 40, 40]",
            "image": upload_file(data, name="phone.jpg", content_type="image/jpeg"),
        },
        format="multipart",
    )
    assert response.status_code == 201, response.content
    label = Label.objects.get(pk=response.json()["id"])
    assert (label.image.width, label.image.height) == (40, 80)
    tile = tile_fit(label.image.file, label.bbox, size=16)
    assert _is_blue(tile.getpixel((8, 8)))
    top = tile_fit(label.image.file, [0, 0, 40, 40], size=16)
    assert _is_red(top.getpixel((8, 8)))


def test_a_box_that_only_fits_the_raw_orientation_is_refused(robot_api, group):
    data, _ = _sideways_photo()
    response = robot_api.post(
        "/api/v1/label-requests/",
        {"attribute_group": "stiffness", "bbox": "[50, 0, 30, 40]", "image": upload_file(data)},
        format="multipart",
    )
    assert response.status_code == 400
    assert "bbox" in response.json()
    assert not Label.objects.exists()


def test_png_transparency_and_palettes_survive(settings):
    img = PILImage.new("P", (8, 8), 1)
    img.putpalette([0, 0, 0, 255, 0, 0] + [0] * 762)
    out = io.BytesIO()
    img.save(out, format="PNG", transparency=0)
    verified = image_verify(out.getvalue())
    with PILImage.open(io.BytesIO(verified.data)) as back:
        assert back.mode == "P" and back.info.get("transparency") == 0
        assert back.convert("RGB").getpixel((3, 3)) == (255, 0, 0)
    rgba = PILImage.new("RGBA", (8, 8), (10, 20, 30, 40))
    out = io.BytesIO()
    rgba.save(out, format="WEBP", lossless=True)
    with PILImage.open(io.BytesIO(image_verify(out.getvalue()).data)) as back:
        assert back.mode == "RGBA" and back.getpixel((1, 1)) == (10, 20, 30, 40)


def test_tile_fit_reads_stored_files(settings):
    """(Crops come from the stored, already upright file, not from the upload.)"""
    data, _ = _sideways_photo()
    verified = image_verify(data)
    tile = tile_fit(ContentFile(verified.data, name="x.jpg"), [0, 0, 40, 40], size=8)
    assert _is_red(tile.getpixel((4, 4)))
