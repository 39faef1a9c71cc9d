"""Django's own request errors under /api/ are 4xx JSON, never a 500 (found by fuzzing)."""

from __future__ import annotations

import json
from urllib.parse import urlencode

import pytest
from django.core.exceptions import ValidationError
from django.test import override_settings

from crowdplatform.labels.models import Label

pytestmark = pytest.mark.django_db


@override_settings(DATA_UPLOAD_MAX_MEMORY_SIZE=2000)
def test_a_body_over_the_upload_limit_is_a_json_413(robot_api):
    body = json.dumps({"grid": [0] * 1000})
    response = robot_api.post(
        "/api/v1/imitation/infer/", data=body, content_type="application/json"
    )
    assert response.status_code == 413
    assert "at most 2000 bytes" in response.json()["detail"]


@override_settings(DATA_UPLOAD_MAX_NUMBER_FIELDS=10)
@pytest.mark.parametrize("path", ["/api/v1/label-requests/", "/api/v1/campaigns/"])
def test_too_many_form_fields_is_a_json_400_and_stores_nothing(robot_api, path):
    form = urlencode([("hints", f"h{i}") for i in range(30)] + [("bbox", "0,0,1,1")])
    response = robot_api.post(path, data=form, content_type="application/x-www-form-urlencoded")
    assert response.status_code == 400
    assert "Too many form fields (at most 10)" in response.json()["detail"]
    assert not Label.objects.exists()


@override_settings(DATA_UPLOAD_MAX_NUMBER_FIELDS=10)
def test_too_many_multipart_fields_is_a_json_400(robot_api):
    response = robot_api.post(
        "/api/v1/imitation/train/",
        data={f"campaign_ids{i}": "1" for i in range(30)},
        format="multipart",
    )
    assert response.status_code == 400
    assert response["Content-Type"] == "application/json"


def test_a_django_validation_error_escaping_a_view_is_a_400_naming_the_field(rf):
    from crowdplatform.core.api import exception_handler

    response = exception_handler(ValidationError({"bbox": ["outside the image"]}), {})
    assert response.status_code == 400
    assert json.loads(response.content) == {"bbox": ["outside the image"]}
