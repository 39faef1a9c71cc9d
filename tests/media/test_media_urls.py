"""Media is fetched only through signed URLs that expire (crowdplatform.media.signing).

Local storage: Django serves ``/media/<name>?expires=&signature=`` after checking the HMAC
and the expiry; unsigned, altered and expired URLs are 403s. S3: presigned URLs, made
without a request to the service (botocore's Stubber stands in for it).
"""

from __future__ import annotations

import time
from urllib.parse import parse_qs, urlsplit

import pytest
from botocore.stub import ANY, Stubber
from django.core.files.storage import default_storage
from django.test import Client

from crowdplatform.accounts.models import RobotClient
from crowdplatform.media import signing
from crowdplatform.media.models import Image
from tests.labels.factories import png_bytes, upload_file

pytestmark = pytest.mark.django_db


def _upload(api, data: bytes | None = None) -> dict:
    response = api.post(
        "/api/v1/images/", {"file": upload_file(data or png_bytes())}, format="multipart"
    )
    assert response.status_code in (200, 201), response.content
    return response.json()


def _path(url: str) -> str:
    parts = urlsplit(url)
    return parts.path + (f"?{parts.query}" if parts.query else "")


def test_the_url_a_robot_gets_serves_its_image_with_safe_headers(robot_api):
    body = _upload(robot_api)
    query = parse_qs(urlsplit(body["url"]).query)
    assert set(query) == {"expires", "signature"}
    response = Client().get(_path(body["url"]))  # no session, no token: the URL is enough
    assert response.status_code == 200
    stored = Image.objects.get(pk=body["id"])
    assert b"".join(response.streaming_content) == stored.file.open("rb").read()
    assert response["Content-Type"] == "image/png"
    assert response["X-Content-Type-Options"] == "nosniff"
    assert response["Content-Disposition"].startswith("inline; filename=")
    assert "private" in response["Cache-Control"]


def test_unsigned_tampered_and_expired_urls_are_refused(robot_api, settings):
    body = _upload(robot_api)
    other = _upload(robot_api)
    url = urlsplit(body["url"])
    query = parse_qs(url.query)
    expires, signature = query["expires"][0], query["signature"][0]
    client = Client()
    refused = {
        "unsigned": url.path,
        "no signature": f"{url.path}?expires={expires}",
        "signature altered": f"{url.path}?expires={expires}&signature={signature[:-2]}xx",
        "expiry moved": f"{url.path}?expires={int(expires) + 3600}&signature={signature}",
        "another file": f"{urlsplit(other['url']).path}?expires={expires}&signature={signature}",
    }
    for what, path in refused.items():
        response = client.get(path)
        assert response.status_code == 403, what
        assert b"PNG" not in response.content
    name = Image.objects.get(pk=body["id"]).file.name
    past = signing.signed_url(name, now=time.time() - 3 * settings.MEDIA_URL_EXPIRY_SECONDS)
    response = client.get(past)
    assert response.status_code == 403 and b"expired" in response.content
    # a signature made with another key does not pass either
    settings.SECRET_KEY = "another-secret-key-" + "x" * 40
    assert client.get(_path(body["url"])).status_code == 403


def test_a_refused_url_says_nothing_about_whether_the_file_exists():
    client = Client()
    for path in ("/media/tilegame/images/00/nothing.png", "/media/../../etc/passwd"):
        assert client.get(path).status_code in (403, 404)
    missing = client.get("/media/tilegame/images/00/nothing.png")
    assert missing.status_code == 403
    signed_missing = client.get(signing.signed_url("tilegame/images/00/nothing.png"))
    assert signed_missing.status_code == 404


def test_a_url_is_valid_at_least_its_lifetime_and_stable_for_a_while(settings):
    settings.MEDIA_URL_EXPIRY_SECONDS = 600
    now = 1_800_000_123.0
    first = signing.signed_url("a/b.png", now=now)
    assert signing.signed_url("a/b.png", now=now + 5) == first  # cacheable
    expires = int(parse_qs(urlsplit(first).query)["expires"][0])
    assert now + 600 <= expires <= now + 900


def test_another_robot_cannot_obtain_a_url_for_an_image_it_did_not_upload(
    robot_api, other_robot_api
):
    mine = _upload(robot_api)
    assert other_robot_api.get(f"/api/v1/images/{mine['id']}/").status_code == 404
    assert other_robot_api.get("/api/v1/images/").json()["count"] == 0
    # naming the stored path in a payload (no image_id, no platform ref) gets no signature
    name = Image.objects.get(pk=mine["id"]).file.name
    for path in (f"/media/{name}", f"/media/{name}?ref=forged"):
        assert signing.item_url({"id": "c1", "image_url": path}, "image_url") == path
        assert Client().get(path).status_code == 403
    # by image_id the HIT kinds check ownership first (hits/kinds/group.images_resolve)
    from hits.kinds import KindValidationError
    from hits.kinds.group import images_resolve

    with pytest.raises(KindValidationError):
        images_resolve(
            [("crops[0].image_id", mine["id"])],
            owner_client=RobotClient.objects.get(name="robot-b"),
            check_owner=True,
        )


def test_hit_pages_sign_stored_images_when_they_are_rendered():
    from crowdplatform.media.templatetags.media_urls import media_items, media_src

    name = "tilegame/images/ab/abc.png"
    reference = signing.media_reference(name)  # what payloads store: fetches nothing
    assert Client().get(reference).status_code == 403
    for item in ({"image_id": 7, "image_url": reference}, {"image_url": reference}):
        url = media_src(item, "image_url")
        assert url.startswith(f"/media/{name}?expires=") and "signature=" in url
    assert media_src({"url": "/static/hits/x.webp"}, "url") == "/static/hits/x.webp"
    [signed] = media_items([{"id": "c1", "image_url": reference}], "image_url")
    assert signed["id"] == "c1" and "signature=" in signed["image_url"]


# --- S3 -----------------------------------------------------------------------------------


@pytest.fixture
def s3(settings):
    settings.MEDIA_STORAGE = "s3"
    settings.AWS_STORAGE_BUCKET_NAME = "media-test"
    settings.AWS_S3_ENDPOINT_URL = "http://minio:9000"
    settings.MEDIA_S3_PUBLIC_ENDPOINT_URL = "https://media.example.org"
    settings.AWS_S3_REGION_NAME = "us-east-1"
    settings.AWS_ACCESS_KEY_ID = "minio-test"
    settings.AWS_SECRET_ACCESS_KEY = "minio-test-secret"
    settings.STORAGES = {
        **settings.STORAGES,
        "default": {"BACKEND": "crowdplatform.core.storage.MediaS3Storage"},
    }
    client = default_storage.connection.meta.client
    with Stubber(client) as stub:
        yield stub
        stub.assert_no_pending_responses()


def test_s3_uploads_go_to_the_bucket_and_urls_are_presigned_for_the_public_host(
    s3, robot_api, settings
):
    s3.add_client_error("head_object", service_error_code="404", http_status_code=404)
    s3.add_response(
        "put_object",
        {"ETag": '"x"'},
        {
            "Bucket": "media-test",
            "Key": ANY,
            "Body": ANY,
            "ContentType": "image/png",
            "ChecksumAlgorithm": ANY,
        },
    )
    body = _upload(robot_api)
    url = urlsplit(body["url"])
    query = parse_qs(url.query)
    stored = Image.objects.get(pk=body["id"])
    assert (url.scheme, url.netloc) == ("https", "media.example.org")
    assert url.path == f"/media-test/{stored.file.name}"
    assert query["X-Amz-Algorithm"] == ["AWS4-HMAC-SHA256"]
    assert query["X-Amz-Expires"] == [str(settings.MEDIA_URL_EXPIRY_SECONDS)]
    assert query["X-Amz-Signature"][0]
    assert query["response-content-disposition"][0].startswith("inline")
    # and nothing is served from this site's /media/ for an S3 deployment's names
    assert Client().get(f"/media/{stored.file.name}").status_code in (403, 404)


def test_a_media_base_url_without_a_path_of_its_own_is_refused_by_the_check(settings):
    from django.core.checks import run_checks

    def problems():
        return [e.msg for e in run_checks() if e.id == "core.E002" and "MEDIA_BASE_URL" in e.hint]

    settings.MEDIA_BASE_URL = "https://media.example.org/media/"
    assert problems() == []
    for bad in ("https://media.example.org/", "media", "ftp://x/media/"):
        settings.MEDIA_BASE_URL = bad
        assert problems(), bad
