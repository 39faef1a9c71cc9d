"""Error messages a new robot developer meets first say what to do (found trying the
README's workflow with curl)."""

from __future__ import annotations

import pytest
from rest_framework.test import APIClient

from tests.labels.factories import platform_group

pytestmark = pytest.mark.django_db


@pytest.mark.parametrize("header", ["Bearer {t}", "{t}"])
def test_a_token_sent_with_the_wrong_scheme_is_told_the_right_one(robot, header):
    client = APIClient()
    client.credentials(HTTP_AUTHORIZATION=header.format(t=robot[1]))
    response = client.get("/api/v1/me/")
    assert response.status_code == 401
    assert "'Authorization: Token <token>'" in response.json()["detail"]


def test_another_scheme_is_left_to_the_session(worker_client):
    """A proxy's Basic auth in front of a staging site must not break signed-in people."""
    worker_client.credentials(HTTP_AUTHORIZATION="Basic eDp5")
    assert worker_client.get("/api/v1/me/").json()["kind"] == "worker"


def test_no_credentials_says_how_to_send_them(anon_client):
    detail = anon_client.get("/api/v1/label-requests/").json()["detail"]
    assert "credentials were not provided" in detail
    assert "Authorization: Token <token>" in detail and "/accounts/login/" in detail


def test_a_missing_trailing_slash_is_pointed_out(robot_api):
    response = robot_api.get("/api/v1/label-requests?status=request")
    assert response.status_code == 404
    assert response.json()["detail"] == (
        "Not found. Did you mean /api/v1/label-requests/ (API paths end with a slash)?"
    )
    assert robot_api.get("/api/v1/no-such-thing").json() == {"detail": "Not found."}


def test_not_found_names_no_model(robot_api):
    for path in ("/api/v1/label-requests/9999/", "/api/v1/campaigns/9999/"):
        response = robot_api.get(path)
        assert response.status_code == 404
        assert response.json() == {"detail": "Not found."}


def test_a_wrong_content_type_lists_the_accepted_ones(robot_api):
    response = robot_api.post("/api/v1/images/", data=b"\x89PNG", content_type="image/png")
    assert response.status_code == 415
    assert "This endpoint accepts multipart/form-data" in response.json()["detail"]


def test_an_unknown_group_lists_the_groups_the_client_can_use(robot_api):
    platform_group("stiffness")
    response = robot_api.post(
        "/api/v1/label-requests/",
        {"attribute_group": "stifness", "bbox": [0, 0, 1, 1], "image_id": 12345},
        format="json",
    )
    assert response.status_code == 400
    body = response.json()
    assert "Unknown attribute group 'stifness'" in body["attribute_group"][0]
    assert "stiffness" in body["attribute_group"][0]
    assert "Unknown image 12345" in body["image_id"][0]
    listing = robot_api.get("/api/v1/label-requests/?attribute_group=stifness")
    assert "one of stiffness" in listing.json()["attribute_group"][0]


def test_another_clients_group_is_not_listed(robot, robot_api, other_robot_api):
    from crowdplatform.labels import services

    robot[0].verified = True
    robot[0].save(update_fields=["verified"])
    services.attribute_group_create(owner=robot[0], name="secret-grasp", attributes=["a", "b"])
    mine = robot_api.get("/api/v1/label-requests/?attribute_group=nope").json()
    theirs = other_robot_api.get("/api/v1/label-requests/?attribute_group=nope").json()
    assert "secret-grasp" in mine["attribute_group"][0]
    assert "secret-grasp" not in theirs["attribute_group"][0]


def test_an_unknown_kind_lists_the_known_ones(robot_api):
    body = {
        "kind": "built",
        "title": "Build a car",
        "reward": "0.10",
        "assignments_per_hit": 1,
        "assignment_duration_seconds": 600,
        "lifetime_seconds": 86400,
        "auto_approval_delay_seconds": 0,
        "payloads": [{"class_name": "car"}],
    }
    response = robot_api.post("/api/v1/campaigns/", body, format="json")
    assert response.status_code == 400
    assert "unknown HIT kind 'built' (known kinds: " in response.json()["kind"][0]
    assert "build" in response.json()["kind"][0]


@pytest.mark.parametrize(
    ("path", "body", "typo"),
    [
        ("/api/v1/label-requests/", {"attribute_group": "stiffness", "min_match": 3}, "min_match"),
        ("/api/v1/campaigns/", {"kind": "build", "assignments": 3}, "assignments"),
        ("/api/v1/attribute-groups/", {"name": "g", "attribute": ["a", "b"]}, "attribute"),
        ("/api/v1/imitation/infer/", {"grid": [0] * 81, "mising": ["red"]}, "mising"),
        ("/api/v1/imitation/candidates/", {"grid": [0] * 81, "class": "car"}, "class"),
        ("/api/v1/imitation/train/", {"campaigns": [1]}, "campaigns"),
    ],
)
def test_a_misspelt_field_is_a_400_naming_it_not_silently_ignored(
    robot, robot_api, path, body, typo
):
    from crowdplatform.labels.models import AttributeGroup, Label

    robot[0].verified = True
    robot[0].save(update_fields=["verified"])
    platform_group("stiffness")
    groups = AttributeGroup.objects.count()
    response = robot_api.post(path, body, format="json")
    assert response.status_code == 400, response.content
    message = response.json()[typo][0]
    assert message.startswith("Unknown field; this endpoint takes ")
    assert not Label.objects.exists() and AttributeGroup.objects.count() == groups


def test_a_multipart_request_with_its_file_is_not_an_unknown_field(robot_api):
    from tests.labels.factories import upload_file

    platform_group("stiffness")
    form = {"attribute_group": "stiffness", "bbox": "0,0,4,4", "image": upload_file()}
    assert robot_api.post("/api/v1/label-requests/", form, format="multipart").status_code == 201
    bad = robot_api.post("/api/v1/images/", {"image": upload_file()}, format="multipart")
    assert bad.status_code == 400 and "image" in bad.json() and "file" in bad.json()


def test_an_unknown_session_status_filter_is_a_400(worker_client):
    response = worker_client.get("/api/v1/game/sessions/?status=playing")
    assert response.status_code == 400
    assert response.json()["status"][0].startswith("Choose one of active")
    assert worker_client.get("/api/v1/game/sessions/?status=active").status_code == 200
