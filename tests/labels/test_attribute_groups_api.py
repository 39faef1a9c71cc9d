"""Attribute groups: platform groups for all, own groups and ground truth for verified clients."""

from __future__ import annotations

import pytest

from crowdplatform.labels.models import Attribute, AttributeGroup, Label
from crowdplatform.media.models import Image
from tests.factories import robot_with_token
from tests.labels.factories import platform_group, png_bytes, upload_file

pytestmark = pytest.mark.django_db


@pytest.fixture
def verified_api(robot, robot_api):
    client = robot[0]
    client.verified = True
    client.save(update_fields=["verified"])
    return robot_api


GROUP = {
    "name": "grasp",
    "description": "How to grasp it",
    "attributes": [
        {"name": "pinch", "supercategory": "precision"},
        {"name": "tripod", "supercategory": "precision"},
        {"name": "power"},
    ],
    "min_matches": 4,
    "accept_confidence": "0.9",
}


def test_every_client_reads_platform_groups(robot_api, other_robot_api):
    group = platform_group(
        name="object-type",
        attributes=[("fork", "cutlery"), ("knife", "cutlery"), ("plate", "dishware")],
    )
    for api in (robot_api, other_robot_api):
        listing = api.get("/api/v1/attribute-groups/").json()
        assert [g["name"] for g in listing["results"]] == ["object-type"]
    detail = robot_api.get(f"/api/v1/attribute-groups/{group.pk}/").json()
    assert detail["platform"] is True
    assert {(a["name"], a["supercategory"]) for a in detail["attributes"]} == {
        ("fork", "cutlery"),
        ("knife", "cutlery"),
        ("plate", "dishware"),
    }
    assert (detail["min_matches"], detail["accept_confidence"]) == (5, 0.95)


def test_a_verified_client_creates_its_own_group(verified_api, other_robot_api):
    response = verified_api.post("/api/v1/attribute-groups/", GROUP, format="json")
    assert response.status_code == 201, response.content
    body = response.json()
    assert body["platform"] is False
    assert [a["name"] for a in body["attributes"]] == ["pinch", "power", "tripod"]
    assert (body["min_matches"], body["accept_confidence"]) == (4, 0.9)
    mine = verified_api.get("/api/v1/attribute-groups/").json()
    assert [g["name"] for g in mine["results"]] == ["grasp"]
    # invisible to everyone else
    assert other_robot_api.get(f"/api/v1/attribute-groups/{body['id']}/").status_code == 404
    assert other_robot_api.get("/api/v1/attribute-groups/").json()["count"] == 0
    # and its requests inherit its thresholds
    image = verified_api.post("/api/v1/images/", {"file": upload_file()}, format="multipart")
    request = verified_api.post(
        "/api/v1/label-requests/",
        {"attribute_group": "grasp", "image_id": image.json()["id"], "bbox": [0, 0, 4, 4]},
        format="json",
    ).json()
    assert (request["min_matches"], request["accept_confidence"]) == (4, 0.9)
    # a stranger cannot use it
    other_image = other_robot_api.post(
        "/api/v1/images/", {"file": upload_file()}, format="multipart"
    ).json()
    refused = other_robot_api.post(
        "/api/v1/label-requests/",
        {"attribute_group": body["id"], "image_id": other_image["id"], "bbox": [0, 0, 4, 4]},
        format="json",
    )
    assert refused.status_code == 400 and "attribute_group" in refused.json()


def test_an_unverified_client_may_not_create_groups(robot_api):
    response = robot_api.post("/api/v1/attribute-groups/", GROUP, format="json")
    assert response.status_code == 403
    assert AttributeGroup.objects.count() == 0


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"name": "Has Spaces"}, "name"),
        ({"name": "42"}, "name"),
        ({"name": "stiffness"}, "name"),  # a platform group's name
        ({"attributes": [{"name": "only-one"}]}, "attributes"),
        ({"attributes": [{"name": "same"}, {"name": "same"}]}, "attributes"),
        ({"attributes": [{"name": "ok"}, {"name": "Not OK"}]}, "attributes"),
        ({"attributes": "pinch"}, "attributes"),
        ({"min_matches": 0}, "min_matches"),
        ({"accept_confidence": "1.01"}, "accept_confidence"),
    ],
)
def test_bad_groups_are_400_naming_the_field(verified_api, change, field):
    platform_group()  # "stiffness"
    before = AttributeGroup.objects.count()
    response = verified_api.post("/api/v1/attribute-groups/", {**GROUP, **change}, format="json")
    assert response.status_code == 400, response.content
    assert field in response.json()
    assert AttributeGroup.objects.count() == before
    assert Attribute.objects.filter(group__owner__isnull=False).count() == 0


def test_the_same_name_twice_for_one_client_is_refused(verified_api):
    assert verified_api.post("/api/v1/attribute-groups/", GROUP, format="json").status_code == 201
    again = verified_api.post("/api/v1/attribute-groups/", GROUP, format="json")
    assert again.status_code == 400 and "name" in again.json()


def test_two_clients_may_use_the_same_group_name(verified_api):
    assert verified_api.post("/api/v1/attribute-groups/", GROUP, format="json").status_code == 201
    client_b, raw = robot_with_token(name="robot-v", verified=True)
    from rest_framework.test import APIClient

    api_b = APIClient()
    api_b.credentials(HTTP_AUTHORIZATION=f"Token {raw}")
    assert api_b.post("/api/v1/attribute-groups/", GROUP, format="json").status_code == 201
    assert AttributeGroup.objects.filter(name="grasp").count() == 2


def _own_group(api) -> int:
    return api.post("/api/v1/attribute-groups/", GROUP, format="json").json()["id"]


def test_the_verified_owner_uploads_ground_truth(verified_api):
    group_id = _own_group(verified_api)
    url = f"/api/v1/attribute-groups/{group_id}/labels/"
    response = verified_api.post(
        url,
        {"attribute": "pinch", "bbox": "0,0,20,20", "image": upload_file(png_bytes(40, 40))},
        format="multipart",
    )
    assert response.status_code == 201, response.content
    body = response.json()
    assert (body["status"], body["attribute"], body["bbox"]) == (
        "ground_truth",
        "pinch",
        [0, 0, 20, 20],
    )
    image_id = body["image_id"]
    by_id = verified_api.post(
        url, {"attribute": "power", "bbox": [0, 0, 5, 5], "image_id": image_id}, format="json"
    )
    assert by_id.status_code == 201
    listing = verified_api.get(url).json()
    assert listing["count"] == 2
    label = Label.objects.get(pk=body["id"])
    assert label.confidence == 1.0 and label.owner.name == "robot-a"


@pytest.mark.parametrize(
    ("payload", "field"),
    [
        ({"attribute": "kick", "bbox": [0, 0, 5, 5]}, "attribute"),
        ({"attribute": "pinch", "bbox": [0, 0, 50, 5]}, "bbox"),
        ({"attribute": "pinch", "bbox": [0, 0, 5]}, "bbox"),
        ({"attribute": "pinch", "bbox": [0, 0, 5, 5], "image_id": None}, "image_id"),
    ],
)
def test_bad_ground_truth_is_400(verified_api, payload, field):
    url = f"/api/v1/attribute-groups/{_own_group(verified_api)}/labels/"
    image = verified_api.post(
        "/api/v1/images/", {"file": upload_file(png_bytes(40, 40))}, format="multipart"
    ).json()
    body = {"image_id": image["id"], **payload}
    if body.get("image_id") is None:
        body.pop("image_id")
    response = verified_api.post(url, body, format="json")
    assert response.status_code == 400, response.content
    assert field in response.json() or "image" in response.json()
    assert Label.objects.count() == 0


def test_ground_truth_permissions(robot, verified_api, other_robot_api):
    group_id = _own_group(verified_api)
    url = f"/api/v1/attribute-groups/{group_id}/labels/"
    payload = {"attribute": "pinch", "bbox": "0,0,5,5", "image": upload_file()}
    # a stranger does not see the group at all
    assert other_robot_api.post(url, payload, format="multipart").status_code == 404
    assert other_robot_api.get(url).status_code == 404
    # platform groups are readable but not writable by clients
    platform = platform_group()
    platform_url = f"/api/v1/attribute-groups/{platform.pk}/labels/"
    response = verified_api.post(
        platform_url, {"attribute": "soft", "bbox": "0,0,5,5", "image": upload_file()}, "multipart"
    )
    assert response.status_code == 403
    # the owner, once no longer verified, may not add ground truth either
    client = robot[0]
    client.verified = False
    client.save(update_fields=["verified"])
    again = verified_api.post(
        url, {"attribute": "pinch", "bbox": "0,0,5,5", "image": upload_file()}, "multipart"
    )
    assert again.status_code == 403
    assert Label.objects.count() == 0 and Image.objects.count() == 0


def test_groups_need_a_robot_token(anon_client, worker_client):
    assert anon_client.get("/api/v1/attribute-groups/").status_code == 401
    assert anon_client.post("/api/v1/attribute-groups/", GROUP, format="json").status_code == 401
    assert worker_client.get("/api/v1/attribute-groups/").status_code == 403
