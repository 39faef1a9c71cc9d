"""Image uploads: only real, whole, reasonably sized PNG/JPEG/WebP; stored once per SHA-256."""

from __future__ import annotations

import hashlib
import io
import struct
import zlib

import pytest
from PIL import Image as PILImage

from crowdplatform.media.images import ImageRejected, image_verify
from crowdplatform.media.models import Image, ImageUpload
from tests.labels.factories import png_bytes, upload_file
from tilegame.atlas import tile_fit

pytestmark = pytest.mark.django_db


def _png_header_only(width: int, height: int) -> bytes:
    """A PNG whose header claims ``width × height`` pixels, with one tiny IDAT."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data))
            + kind
            + data
            + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
        )

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", zlib.compress(b"\x00" * 16))
        + chunk(b"IEND", b"")
    )


@pytest.mark.parametrize("fmt", ["PNG", "JPEG", "WEBP"])
def test_accepted_formats_report_size_and_hash(fmt):
    data = png_bytes(40, 30, fmt=fmt)
    verified = image_verify(data)
    assert (verified.format, verified.width, verified.height) == (fmt, 40, 30)
    # the hash of what is stored (the re-encoded bytes), which a download can be checked by
    assert verified.sha256 == hashlib.sha256(verified.data).hexdigest()
    assert PILImage.open(io.BytesIO(verified.data)).format == fmt


def test_other_formats_and_non_images_are_refused():
    gif = io.BytesIO()
    PILImage.new("RGB", (8, 8)).save(gif, format="GIF")
    for data in (gif.getvalue(), b"<html>not an image</html>", b"\x89PNG\r\n\x1a\n garbage"):
        with pytest.raises(ImageRejected):
            image_verify(data)


def test_truncated_image_is_refused():
    data = png_bytes(200, 200, colour=None)
    with pytest.raises(ImageRejected, match="truncated|corrupt"):
        image_verify(data[: len(data) // 2])
    jpeg = png_bytes(200, 200, fmt="JPEG")
    with pytest.raises(ImageRejected):
        image_verify(jpeg[: len(jpeg) - 200])


def test_decompression_bomb_is_refused_before_decoding(settings):
    # 30000 × 30000 = 900 megapixels claimed in a file of a few dozen bytes.
    bomb = _png_header_only(30_000, 30_000)
    assert len(bomb) < 100
    with pytest.raises(ImageRejected, match="too large"):
        image_verify(bomb)
    settings.MEDIA_MAX_IMAGE_PIXELS = 1000
    with pytest.raises(ImageRejected, match="too large"):
        image_verify(png_bytes(40, 30))  # 1200 pixels


def test_byte_limit(settings):
    settings.MEDIA_MAX_IMAGE_BYTES = 100
    with pytest.raises(ImageRejected, match="larger than 100 bytes"):
        image_verify(png_bytes(64, 64))


def test_an_atlas_tile_is_a_square_of_the_box():
    img = PILImage.new("RGB", (100, 50), "white")
    for x in range(50, 100):
        for y in range(50):
            img.putpixel((x, y), (255, 0, 0))
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    buf.seek(0)
    from django.core.files.base import ContentFile

    tile = tile_fit(ContentFile(buf.getvalue(), name="x.png"), [50, 0, 50, 50], size=32)
    assert tile.size == (32, 32)
    assert tile.getpixel((16, 16)) == (255, 0, 0)


# --- the API -------------------------------------------------------------------------------


def test_upload_returns_the_image_and_an_identical_upload_the_same_one(robot_api, settings):
    data = png_bytes(64, 48)
    first = robot_api.post("/api/v1/images/", {"file": upload_file(data)}, format="multipart")
    assert first.status_code == 201, first.content
    body = first.json()
    stored_bytes = image_verify(data).data
    assert body["sha256"] == hashlib.sha256(stored_bytes).hexdigest()
    assert (body["width"], body["height"]) == (64, 48)
    again = robot_api.post("/api/v1/images/", {"file": upload_file(data)}, format="multipart")
    assert again.status_code == 200
    assert again.json()["id"] == body["id"]
    assert Image.objects.count() == 1
    stored = Image.objects.get()
    assert (settings.MEDIA_ROOT / stored.file.name).read_bytes() == stored_bytes
    assert robot_api.get(f"/api/v1/images/{body['id']}/").json()["sha256"] == body["sha256"]


def test_same_bytes_from_another_client_are_stored_once_but_not_revealed(
    robot_api, other_robot_api
):
    data = png_bytes()
    a = robot_api.post("/api/v1/images/", {"file": upload_file(data)}, format="multipart")
    assert other_robot_api.get(f"/api/v1/images/{a.json()['id']}/").status_code == 404
    b = other_robot_api.post("/api/v1/images/", {"file": upload_file(data)}, format="multipart")
    assert b.status_code == 201  # new for robot-b: no hint that robot-a has it
    assert b.json()["id"] == a.json()["id"]
    assert Image.objects.count() == 1 and ImageUpload.objects.count() == 2
    assert other_robot_api.get("/api/v1/images/").json()["count"] == 1


@pytest.mark.parametrize(
    "payload",
    [
        {},
        {"file": ""},
        {"file": "not-a-file"},
    ],
)
def test_missing_file_is_a_400_naming_file(robot_api, payload):
    response = robot_api.post("/api/v1/images/", payload, format="multipart")
    assert response.status_code == 400
    assert "file" in response.json()
    assert Image.objects.count() == 0


def test_fake_truncated_and_huge_uploads_are_400_and_store_nothing(robot_api, settings):
    fake = upload_file(b"GIF89a but really a text file", name="cat.png")
    truncated_data = png_bytes(300, 300)
    truncated = upload_file(truncated_data[: len(truncated_data) // 3])
    bomb = upload_file(_png_header_only(20_000, 20_000), name="bomb.png")
    for upload in (fake, truncated, bomb):
        response = robot_api.post("/api/v1/images/", {"file": upload}, format="multipart")
        assert response.status_code == 400, response.content
        assert "file" in response.json()
    assert Image.objects.count() == 0
    assert not (settings.MEDIA_ROOT / "tilegame").exists()


def test_images_are_for_robot_clients_only(anon_client, worker_client):
    assert anon_client.get("/api/v1/images/").status_code == 401
    response = anon_client.post("/api/v1/images/", {"file": upload_file()}, format="multipart")
    assert response.status_code == 401
    assert worker_client.get("/api/v1/images/").status_code == 403
    assert Image.objects.count() == 0
