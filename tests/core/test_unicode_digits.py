"""Text that ``str.isdigit()`` calls digits but ``int()`` refuses ("²", "--5") is a 400 naming
the field, not a 500 (found by schemathesis on attribute_group)."""

from __future__ import annotations

import pytest

from hits.kinds import KindValidationError
from hits.kinds.rate import clean_answer
from tests.labels.factories import platform_group, stored_image

pytestmark = pytest.mark.django_db

ODD = ["²3", "٣x", "--5", "¹"]


@pytest.mark.parametrize("text", ODD)
def test_odd_digits_as_an_attribute_group_are_a_400(robot, robot_api, text):
    platform_group("stiffness")
    image = stored_image(robot[0])
    body = {"attribute_group": text, "bbox": [0, 0, 4, 4], "image_id": image.pk}
    response = robot_api.post("/api/v1/label-requests/", body, format="json")
    assert response.status_code == 400 and "attribute_group" in response.json()
    listing = robot_api.get("/api/v1/label-requests/", {"attribute_group": text})
    assert listing.status_code == 400 and "attribute_group" in listing.json()


@pytest.mark.parametrize("text", ODD)
def test_odd_digits_in_a_bbox_are_a_400(robot, robot_api, text):
    platform_group("stiffness")
    image = stored_image(robot[0])
    body = {"attribute_group": "stiffness", "bbox": [text, 0, 4, 4], "image_id": image.pk}
    response = robot_api.post("/api/v1/label-requests/", body, format="json")
    assert response.status_code == 400 and "bbox" in response.json()


@pytest.mark.parametrize("text", ODD)
def test_odd_digits_as_a_hint_are_a_400(robot, robot_api, text):
    platform_group("stiffness")
    image = stored_image(robot[0])
    body = {"attribute_group": "stiffness", "bbox": [0, 0, 4, 4], "image_id": image.pk}
    response = robot_api.post("/api/v1/label-requests/", {**body, "hints": [text]}, format="json")
    assert response.status_code == 400 and "hints" in response.json()


@pytest.mark.parametrize("text", ODD)
def test_odd_digits_as_a_game_group_are_a_400(worker_client, text):
    response = worker_client.post(
        "/api/v1/game/sessions/", {"attribute_group": text}, format="json"
    )
    assert response.status_code == 400 and "attribute_group" in response.json()


@pytest.mark.parametrize("text", ODD)
def test_odd_digits_as_a_rating_name_the_model(text):
    payload = {"class_name": "car", "models": [{"id": "m1", "grid": [1] + [0] * 80}]}
    with pytest.raises(KindValidationError) as exc:
        clean_answer({"ratings": {"m1": text}}, payload)
    assert "ratings[m1]" in exc.value.errors
