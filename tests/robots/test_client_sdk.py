"""The Python SDK against a real HTTP server: a robot's whole conversation with the platform."""

from __future__ import annotations

import io

import pytest

from crowdplatform.accounts.services import robot_token_issue
from crowdplatform.labels.models import Label
from robots.client import Client, CrowdPlatformError
from tests.factories import RobotClientFactory
from tests.labels.factories import ground_truth, platform_group, png_bytes

pytestmark = pytest.mark.django_db(transaction=True)


@pytest.fixture
def sdk(live_server):
    client = RobotClientFactory(name="sdk-robot")
    return Client(live_server.url, robot_token_issue(client=client))


def test_a_robot_uploads_requests_polls_and_withdraws_a_label(sdk, live_server):
    platform_group("stiffness")
    assert sdk.me()["robot_client"]["name"] == "sdk-robot"

    image = sdk.upload_image(io.BytesIO(png_bytes(80, 60)))
    assert (image["width"], image["height"]) == (80, 60)
    again = sdk.upload_image(io.BytesIO(png_bytes(80, 60, colour=(1, 2, 3))))
    assert again["id"] != image["id"]

    by_id = sdk.request_label(
        attribute_group="stiffness", bbox=[0, 0, 40, 30], image_id=image["id"], hints=["soft"]
    )
    assert by_id["status"] == "request"
    with_file = sdk.request_label(
        attribute_group="stiffness",
        bbox=[10, 10, 20, 20],
        image=io.BytesIO(png_bytes(64, 64)),
        min_matches=3,
        hints=["soft", "hard"],
    )
    assert with_file["matches"] == 0
    assert {label["id"] for label in sdk.labels()} == {by_id["id"], with_file["id"]}
    assert sdk.label(with_file["id"])["wilson_95"] == [0.0, 1.0]

    sdk.withdraw_label(by_id["id"])
    assert Label.objects.get(pk=by_id["id"]).status == "withdrawn"
    assert [g["name"] for g in sdk.attribute_groups()] == ["stiffness"]


def test_errors_carry_the_status_and_the_field(sdk):
    platform_group("stiffness")
    image = sdk.upload_image(io.BytesIO(png_bytes(20, 20)))
    with pytest.raises(CrowdPlatformError) as excinfo:
        sdk.request_label(attribute_group="stiffness", bbox=[0, 0, 50, 50], image_id=image["id"])
    assert excinfo.value.status == 400
    assert "bbox" in excinfo.value.payload
    with pytest.raises(CrowdPlatformError) as excinfo:
        sdk.label(999999)
    assert excinfo.value.status == 404
    with pytest.raises(ValueError, match="exactly one"):
        sdk.request_label(attribute_group="stiffness", bbox=[0, 0, 1, 1])


def test_a_robot_posts_a_build_campaign_and_asks_the_imitation_api(sdk):
    campaign = sdk.create_campaign(
        kind="build",
        title="Build a house",
        description="Use the blocks.",
        instructions="Build a house with a roof.",
        reward="0.20",
        assignments_per_hit=2,
        assignment_duration_seconds=900,
        lifetime_seconds=86400,
        auto_approval_delay_seconds=3600,
        config={"specified": "partial"},
        payloads=[{"class_name": "house"}],
        publish=True,
    )
    assert campaign["status"] == "published"
    assert sdk.campaign(campaign["id"])["progress"]["needed"] == 2
    grid = [0] * 81
    grid[40] = 1
    with pytest.raises(CrowdPlatformError) as excinfo:
        sdk.imitation_infer(grid)
    assert excinfo.value.status == 409  # no goal model trained yet
    with pytest.raises(CrowdPlatformError) as excinfo:
        sdk.imitation_infer([7] * 81)
    assert excinfo.value.status == 400 and "grid" in excinfo.value.payload


def test_a_stranger_token_is_refused(live_server):
    stranger = Client(live_server.url, "not-a-token")
    with pytest.raises(CrowdPlatformError) as excinfo:
        stranger.me()
    assert excinfo.value.status == 401


def test_ground_truth_group_is_readable(sdk):
    group = platform_group("stiffness")
    ground_truth(group, "soft")
    names = [a["name"] for a in next(iter(sdk.attribute_groups()))["attributes"]]
    assert set(names) == {"soft", "medium", "hard"}


def test_a_robot_grades_items_and_runs_a_pipeline_through_the_sdk(sdk):
    items = [{"id": f"m{i}", "kind": "image", "url": f"/media/m{i}.png"} for i in range(4)]
    campaign = sdk.create_grading_campaign(items, repeats=1, publish=True)
    assert campaign["kind"] == "grade" and campaign["status"] == "published"
    consensus = sdk.campaign_consensus(campaign["id"])
    assert consensus["winners"] == {} and consensus["unusable"] == []
    image = sdk.upload_image(io.BytesIO(png_bytes(80, 60)))
    pipeline = sdk.create_pipeline([image["id"]], title="cups")
    assert (pipeline["stage"], pipeline["status"]) == ("outline", "running")
    assert sdk.pipeline(pipeline["id"])["outline_campaign"] == pipeline["outline_campaign"]
    assert [p["id"] for p in sdk.pipelines()] == [pipeline["id"]]
    with pytest.raises(CrowdPlatformError) as refused:
        sdk.create_pipeline([])
    assert refused.value.status == 400 and "image_ids" in refused.value.payload
