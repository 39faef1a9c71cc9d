"""The schema describes what a label request really returns (clients generated from it
must accept a request nobody is playing yet; found by schemathesis)."""

from __future__ import annotations

import pytest
from drf_spectacular.generators import SchemaGenerator

from tests.labels.factories import label_request

pytestmark = pytest.mark.django_db


def test_a_fresh_request_fits_its_schema(robot, robot_api):
    label = label_request(robot[0])
    body = robot_api.get(f"/api/v1/label-requests/{label.pk}/").json()
    assert body["eta_seconds"] is None and body["callback_url"] == ""
    schema = SchemaGenerator().get_schema(request=None, public=True)
    props = schema["components"]["schemas"]["LabelRequest"]["properties"]
    assert props["eta_seconds"].get("nullable") is True
    assert props["callback_url"]["type"] == "string" and "format" not in props["callback_url"]
    for name in ("accepted_at", "withdrawn_at", "attribute"):
        assert body[name] is None and props[name].get("nullable") is True, name
