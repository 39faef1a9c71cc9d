"""A declared body over the limit is refused before anything reads it (uploaded files
would otherwise be streamed to disk whatever their size, even by anonymous POSTs)."""

from __future__ import annotations

import pytest
from django.test import Client

from crowdplatform.media.models import Image
from crowdplatform.middleware import max_body_bytes

pytestmark = pytest.mark.django_db


def test_the_default_limit_leaves_room_for_the_largest_image_upload(settings):
    from crowdplatform.media.images import max_bytes

    assert max_body_bytes() > max_bytes()
    assert max_body_bytes() > settings.DATA_UPLOAD_MAX_MEMORY_SIZE


def test_an_oversized_api_upload_is_a_json_413_and_stores_nothing(settings, robot_api):
    settings.REQUEST_MAX_BODY_BYTES = 4000
    from tests.labels.factories import upload_file

    big = upload_file(b"\x89PNG" + b"\0" * 8000)
    response = robot_api.post("/api/v1/images/", {"file": big}, format="multipart")
    assert response.status_code == 413
    assert "at most 4000" in response.json()["detail"]
    assert not Image.objects.exists()


def test_an_oversized_anonymous_post_to_a_page_is_413(settings):
    settings.REQUEST_MAX_BODY_BYTES = 4000
    response = Client().post("/accounts/login/", {"username": "x" * 8000, "password": "y"})
    assert response.status_code == 413
    assert response["Content-Type"].startswith("text/plain")


def test_bodies_within_the_limit_pass(settings, robot_api):
    settings.REQUEST_MAX_BODY_BYTES = 4000
    assert robot_api.post("/api/v1/imitation/infer/", {"grid": [0]}, format="json").status_code in (
        400,
        409,
    )
