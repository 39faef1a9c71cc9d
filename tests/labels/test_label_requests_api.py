"""The label-request API as a robot client uses it, and as strangers are refused."""

from __future__ import annotations

import json
from decimal import Decimal

import pytest

from crowdplatform.labels.models import Label
from crowdplatform.media.models import Image
from tests.labels.factories import (
    game_session,
    label_request,
    platform_group,
    png_bytes,
    record,
    upload_file,
)

pytestmark = pytest.mark.django_db


@pytest.fixture
def image_id(robot_api):
    response = robot_api.post(
        "/api/v1/images/", {"file": upload_file(png_bytes(100, 80))}, format="multipart"
    )
    return response.json()["id"]


def _create(api, **payload):
    return api.post("/api/v1/label-requests/", payload, format="json")


def test_create_with_an_uploaded_image_id_and_poll_it(robot_api, group, image_id):
    response = _create(
        robot_api,
        attribute_group="stiffness",
        image_id=image_id,
        bbox=[10, 20, 30, 40],
        hints=["soft", "medium"],
        min_matches=3,
        accept_confidence=0.8,
        callback_url="https://robot.example.org/hook",
    )
    assert response.status_code == 201, response.content
    body = response.json()
    assert body["status"] == "request"
    assert body["attribute_group"] == "stiffness"
    assert body["bbox"] == [10, 20, 30, 40]
    assert body["hints"] == ["medium", "soft"]
    assert (body["min_matches"], body["accept_confidence"]) == (3, 0.8)
    assert body["attribute"] is None and body["matches"] == 0 and body["counts"] == {}
    assert body["wilson_95"] == [0.0, 1.0]
    assert body["eta_seconds"] is None  # nobody is playing
    detail = robot_api.get(f"/api/v1/label-requests/{body['id']}/").json()
    assert detail["id"] == body["id"] and detail["image_id"] == image_id


def test_thresholds_default_to_the_groups(robot_api, image_id):
    platform_group(name="object-type", attributes=["fork", "knife"], min_matches=7)
    body = _create(
        robot_api, attribute_group="object-type", image_id=image_id, bbox=[0, 0, 5, 5]
    ).json()
    assert (body["min_matches"], body["accept_confidence"]) == (7, 0.95)


def test_group_by_id_works_too(robot_api, group, image_id):
    response = _create(robot_api, attribute_group=group.pk, image_id=image_id, bbox=[0, 0, 5, 5])
    assert response.status_code == 201
    assert response.json()["attribute_group_id"] == group.pk


def test_create_with_a_new_image_in_a_multipart_form(robot_api, group):
    data = png_bytes(50, 50)
    response = robot_api.post(
        "/api/v1/label-requests/",
        {
            "attribute_group": "stiffness",
            "bbox": "5,5,20,20",
            "image": upload_file(data),
            "hints": "soft,hard",
        },
        format="multipart",
    )
    assert response.status_code == 201, response.content
    body = response.json()
    assert body["bbox"] == [5, 5, 20, 20] and body["hints"] == ["hard", "soft"]
    image = Image.objects.get(pk=body["image_id"])
    assert (image.width, image.height) == (50, 50)
    # the uploaded image now belongs to the client and can be reused by id
    again = _create(robot_api, attribute_group="stiffness", image_id=image.pk, bbox=[0, 0, 50, 50])
    assert again.status_code == 201


def test_multipart_bbox_as_json_text(robot_api, group):
    response = robot_api.post(
        "/api/v1/label-requests/",
        {"attribute_group": "stiffness", "bbox": "[1, 2, 3, 4]", "image": upload_file()},
        format="multipart",
    )
    assert response.status_code == 201, response.content
    assert response.json()["bbox"] == [1, 2, 3, 4]


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"bbox": [0, 0, 0, 10]}, "bbox"),
        ({"bbox": [0, 0, 10, -1]}, "bbox"),
        ({"bbox": [-1, 0, 10, 10]}, "bbox"),
        ({"bbox": [90, 0, 20, 10]}, "bbox"),  # sticks out of the 100 × 80 image
        ({"bbox": [0, 70, 10, 11]}, "bbox"),
        ({"bbox": [1, 2, 3]}, "bbox"),
        ({"bbox": "wide"}, "bbox"),
        ({"bbox": [1.5, 2, 3, 4]}, "bbox"),
        ({"attribute_group": "no-such-group"}, "attribute_group"),
        ({"attribute_group": 999999}, "attribute_group"),
        ({"hints": ["soft", "squishy"]}, "hints"),
        ({"min_matches": 0}, "min_matches"),
        ({"accept_confidence": 1.5}, "accept_confidence"),
        ({"accept_confidence": 0}, "accept_confidence"),
        ({"callback_url": "ftp://robot.example.org/x"}, "callback_url"),
        ({"callback_url": "not a url"}, "callback_url"),
        ({"image_id": 999999}, "image_id"),
    ],
)
def test_bad_input_is_a_400_naming_the_field_and_stores_nothing(
    robot_api, group, image_id, change, field
):
    payload = {"attribute_group": "stiffness", "image_id": image_id, "bbox": [0, 0, 10, 10]}
    payload.update(change)
    response = _create(robot_api, **payload)
    assert response.status_code == 400, response.content
    assert field in response.json(), response.json()
    assert Label.objects.count() == 0


def test_missing_fields_are_named(robot_api, group):
    response = _create(robot_api)
    assert response.status_code == 400
    assert {"attribute_group", "bbox"} <= set(response.json())


def test_neither_or_both_image_and_image_id(robot_api, group, image_id):
    neither = _create(robot_api, attribute_group="stiffness", bbox=[0, 0, 5, 5])
    assert neither.status_code == 400 and "image" in neither.json()
    both = robot_api.post(
        "/api/v1/label-requests/",
        {
            "attribute_group": "stiffness",
            "bbox": "0,0,5,5",
            "image_id": str(image_id),
            "image": upload_file(),
        },
        format="multipart",
    )
    assert both.status_code == 400 and "image_id" in both.json()
    assert Label.objects.count() == 0 and Image.objects.count() == 1


def test_a_bad_image_file_or_bad_box_with_a_new_image_stores_nothing(robot_api, group, settings):
    base = {"attribute_group": "stiffness", "bbox": "0,0,10,10"}
    fake = robot_api.post(
        "/api/v1/label-requests/",
        {**base, "image": upload_file(b"%PDF-1.4 not an image", name="x.jpg")},
        format="multipart",
    )
    assert fake.status_code == 400 and "image" in fake.json()
    data = png_bytes(300, 300)
    truncated = robot_api.post(
        "/api/v1/label-requests/",
        {**base, "image": upload_file(data[:500])},
        format="multipart",
    )
    assert truncated.status_code == 400 and "image" in truncated.json()
    outside = robot_api.post(
        "/api/v1/label-requests/",
        {**base, "bbox": "0,0,64,49", "image": upload_file(png_bytes(64, 48))},
        format="multipart",
    )
    assert outside.status_code == 400 and "bbox" in outside.json()
    settings.MEDIA_MAX_IMAGE_BYTES = 1000
    huge = robot_api.post(
        "/api/v1/label-requests/",
        {**base, "image": upload_file(png_bytes(400, 400, colour=None))},
        format="multipart",
    )
    assert huge.status_code == 400 and "larger than 1000 bytes" in huge.json()["image"][0]
    assert Label.objects.count() == 0 and Image.objects.count() == 0
    assert not (settings.MEDIA_ROOT / "tilegame").exists()


def test_another_clients_image_id_is_unknown(robot_api, other_robot_api, group, image_id):
    response = _create(
        other_robot_api, attribute_group="stiffness", image_id=image_id, bbox=[0, 0, 5, 5]
    )
    assert response.status_code == 400 and "image_id" in response.json()


def test_list_filters_and_pagination(robot, robot_api, group):
    client = robot[0]
    other = platform_group(name="object-type", attributes=["fork", "knife", "spoon"])
    open_one = label_request(client, group)
    withdrawn = label_request(client, group)
    robot_api.delete(f"/api/v1/label-requests/{withdrawn.pk}/")
    typed = label_request(client, other)
    everything = robot_api.get("/api/v1/label-requests/").json()
    assert everything["count"] == 3
    assert [r["id"] for r in everything["results"]] == [typed.pk, withdrawn.pk, open_one.pk]
    by_status = robot_api.get("/api/v1/label-requests/?status=withdrawn").json()
    assert [r["id"] for r in by_status["results"]] == [withdrawn.pk]
    by_group = robot_api.get("/api/v1/label-requests/?attribute_group=object-type").json()
    assert [r["id"] for r in by_group["results"]] == [typed.pk]
    by_id = robot_api.get(f"/api/v1/label-requests/?attribute_group={group.pk}").json()
    assert by_id["count"] == 2
    page = robot_api.get("/api/v1/label-requests/?page_size=2").json()
    assert len(page["results"]) == 2 and page["next"]
    bad = robot_api.get("/api/v1/label-requests/?status=maybe")
    assert bad.status_code == 400 and "status" in bad.json()
    bad_group = robot_api.get("/api/v1/label-requests/?attribute_group=nope")
    assert bad_group.status_code == 400 and "attribute_group" in bad_group.json()


def test_detail_shows_counts_confidence_and_wilson(robot, robot_api, share_group):
    group = share_group  # the share rule: confidence = 8 of 10 matches
    label = label_request(robot[0], group, min_matches=10)
    for attribute in ["soft"] * 8 + ["hard"] * 2:
        record(label, attribute, game_session(group))
    body = robot_api.get(f"/api/v1/label-requests/{label.pk}/").json()
    assert body["counts"] == {"soft": 8, "hard": 2}
    assert body["matches"] == 10 and body["attribute"] == "soft"
    assert body["confidence"] == pytest.approx(0.8)
    low, high = body["wilson_95"]
    assert low == pytest.approx(0.4902, abs=1e-4) and high == pytest.approx(0.9433, abs=1e-4)
    assert body["status"] == "request"  # 80 % < 95 %


def test_a_stranger_gets_404_for_everything(robot, robot_api, other_robot_api, group):
    label = label_request(robot[0], group)
    url = f"/api/v1/label-requests/{label.pk}/"
    assert other_robot_api.get(url).status_code == 404
    assert other_robot_api.delete(url).status_code == 404
    assert other_robot_api.get("/api/v1/label-requests/").json()["count"] == 0
    label.refresh_from_db()
    assert label.status == "request"


def test_unauthenticated_is_401_and_session_users_403(anon_client, worker_client, robot, group):
    label = label_request(robot[0], group)
    for method, url in [
        ("get", "/api/v1/label-requests/"),
        ("post", "/api/v1/label-requests/"),
        ("get", f"/api/v1/label-requests/{label.pk}/"),
        ("delete", f"/api/v1/label-requests/{label.pk}/"),
    ]:
        assert getattr(anon_client, method)(url).status_code == 401, (method, url)
        assert getattr(worker_client, method)(url).status_code == 403, (method, url)
    bad = anon_client.get("/api/v1/label-requests/", HTTP_AUTHORIZATION="Token not-a-real-token")
    assert bad.status_code == 401


def test_withdraw_keeps_the_label_and_takes_it_out_of_games(robot, robot_api, group):
    from crowdplatform.labels.selectors import open_requests_for_game

    label = label_request(robot[0], group)
    attributes = list(group.attributes.all())
    assert open_requests_for_game(group, attributes, 5) == [label]
    response = robot_api.delete(f"/api/v1/label-requests/{label.pk}/")
    assert response.status_code == 204
    label.refresh_from_db()
    assert label.status == "withdrawn" and label.withdrawn_at is not None
    assert open_requests_for_game(group, attributes, 5) == []
    assert robot_api.get(f"/api/v1/label-requests/{label.pk}/").json()["status"] == "withdrawn"
    assert robot_api.delete(f"/api/v1/label-requests/{label.pk}/").status_code == 204
    outcome = record(label, "soft", game_session(group))
    assert not outcome.recorded and outcome.reason == "closed"


def test_withdrawing_an_accepted_label_is_a_409(robot, robot_api, group):
    label = label_request(robot[0], group, min_matches=1, accept_confidence=Decimal("0.8"))
    assert record(label, "hard", game_session(group)).accepted
    response = robot_api.delete(f"/api/v1/label-requests/{label.pk}/")
    assert response.status_code == 409
    label.refresh_from_db()
    assert label.status == "accepted"


def test_ground_truth_is_not_a_label_request(robot, robot_api, group):
    from tests.labels.factories import ground_truth

    truth = ground_truth(group, "soft")
    assert robot_api.get(f"/api/v1/label-requests/{truth.pk}/").status_code == 404


def test_the_schema_documents_the_endpoints(robot_api):
    schema = robot_api.get("/api/schema/", HTTP_ACCEPT="application/vnd.oai.openapi+json")
    paths = json.loads(schema.content)["paths"]
    assert "/api/v1/label-requests/{id}/" in paths
    assert "/api/v1/attribute-groups/{id}/labels/" in paths
    assert "/api/v1/images/" in paths
