"""The schema states every status code an endpoint can answer (crowdplatform.core.schema)
and what the serializers enforce; the API enforces what the schema states."""

from __future__ import annotations

import pytest
from drf_spectacular.generators import SchemaGenerator

pytestmark = pytest.mark.django_db


@pytest.fixture(scope="module")
def spec():
    return SchemaGenerator().get_schema(request=None, public=True)


def _operations(spec):
    for path, item in spec["paths"].items():
        for method, operation in item.items():
            yield path, method.upper(), operation


def test_every_operation_declares_the_errors_it_can_answer(spec):
    for path, method, operation in _operations(spec):
        codes = set(operation["responses"])
        assert {"400", "429", "503"} <= codes, (method, path)
        assert {"401", "403"} <= codes, (method, path)  # every API operation needs a caller
        if "{" in path:
            assert "404" in codes, (method, path)
        if method in {"POST", "PUT", "PATCH", "DELETE"}:
            assert "409" in codes, (method, path)
        if "requestBody" in operation:
            assert {"413", "415"} <= codes, (method, path)
        for code in ("429", "503"):
            assert "Retry-After" in operation["responses"][code]["headers"]
    errors = spec["components"]["schemas"]
    assert errors["ErrorDetail"]["required"] == ["detail"]
    assert "ValidationError" in errors


def test_request_schemas_state_what_the_serializers_enforce(spec):
    schemas = spec["components"]["schemas"]
    bbox = schemas["LabelRequestCreateRequest"]["properties"]["bbox"]
    assert bbox["items"]["minimum"] == 0 and bbox["minItems"] == bbox["maxItems"] == 4
    assert schemas["RobotJobClaimCreateRequest"]["properties"]["kinds"]["minItems"] == 1
    confidence = schemas["LabelRequestCreateRequest"]["properties"]["accept_confidence"]
    assert confidence["pattern"] == r"^\d{1,1}(?:\.\d{1,4})?$"  # "" and "-1" do not match
    listing = spec["paths"]["/api/v1/images/"]["get"]["parameters"]
    page_size = next(p for p in listing if p["name"] == "page_size")
    assert page_size["schema"] == {"type": "integer", "minimum": 1}
    # an inferred body is JSON only; the file uploads declare multipart themselves
    claim = spec["paths"]["/api/v1/robot-jobs/claim/"]["post"]["requestBody"]["content"]
    assert list(claim) == ["application/json"]
    upload = spec["paths"]["/api/v1/images/"]["post"]["requestBody"]["content"]
    assert list(upload) == ["multipart/form-data"]


@pytest.mark.parametrize("value", ["null", "", "0", "-3", "abc", "1.5"])
def test_a_page_size_that_is_not_a_whole_number_from_1_is_a_400(robot_api, value):
    response = robot_api.get(f"/api/v1/images/?page_size={value}")
    assert response.status_code == 400
    assert "page_size" in response.json()


def test_a_large_page_size_gets_the_largest_page(robot_api):
    assert robot_api.get("/api/v1/images/?page_size=5000").status_code == 200
    assert robot_api.get("/api/v1/images/?page=last").status_code == 404


def test_a_json_number_for_a_text_field_is_refused_naming_it(robot_api):
    response = robot_api.post(
        "/api/v1/robot-jobs/claim/", {"claim_id": 7, "kinds": ["generic"]}, format="json"
    )
    assert response.status_code == 400
    assert "claim_id" in response.json()


def test_a_post_to_an_unknown_api_url_is_a_json_404_even_with_a_session(worker_client):
    response = worker_client.post("/api/v1/campaigns/0.5/finish/", {}, format="json")
    assert response.status_code == 404
    assert response["Content-Type"] == "application/json"
