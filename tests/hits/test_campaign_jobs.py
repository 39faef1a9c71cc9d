"""A campaign's ``on_finish_job``: validated at creation (a 400 naming the field), and the
job is created once when the campaign finishes, whoever finishes it and however often."""

from __future__ import annotations

from datetime import timedelta

import pytest
from django.utils import timezone

from hits.models import Campaign
from hits.services import campaign_finish, campaigns_finish_expired
from robots.jobs.models import RobotJob

pytestmark = pytest.mark.django_db

BUILD = {"kind": "build_model", "payload": {"grid": "from the campaign"}}


def body(**overrides):
    data = {
        "kind": "yesno",
        "title": "Is it a cup?",
        "reward": "0.05",
        "assignments_per_hit": 1,
        "assignment_duration_seconds": 600,
        "lifetime_seconds": 86400,
        "auto_approval_delay_seconds": 3600,
        "payloads": [{"question": "Cup?"}],
        "publish": True,
    }
    data.update(overrides)
    return data


def create(api, **overrides) -> Campaign:
    response = api.post("/api/v1/campaigns/", body(**overrides), format="json")
    assert response.status_code == 201, response.json()
    assert response.json()["on_finish_job"] == overrides.get("on_finish_job")
    return Campaign.objects.get(pk=response.json()["id"])


def test_finishing_twice_makes_one_job_for_the_owner(
    robot, robot_api, other_robot_api, django_capture_on_commit_callbacks
):
    campaign = create(robot_api, on_finish_job=BUILD)
    with django_capture_on_commit_callbacks(execute=True):
        assert robot_api.post(f"/api/v1/campaigns/{campaign.pk}/finish/").status_code == 200
        assert robot_api.post(f"/api/v1/campaigns/{campaign.pk}/finish/").status_code == 200
    job = RobotJob.objects.get()
    assert job.client == robot[0] and job.kind == "build_model"
    assert job.key == f"campaign:{campaign.pk}:finished"
    assert (
        job.payload["campaign"]["id"] == campaign.pk and job.payload["grid"] == "from the campaign"
    )
    assert other_robot_api.get("/api/v1/robot-jobs/").json()["results"] == []
    assert other_robot_api.get(f"/api/v1/robot-jobs/{job.pk}/").status_code == 404


def test_the_expiry_sweep_dispatches_it_once_even_racing_a_finish(
    robot, robot_api, django_capture_on_commit_callbacks
):
    campaign = create(robot_api, on_finish_job=BUILD)  # no callback_url: still a job
    Campaign.objects.filter(pk=campaign.pk).update(expires_at=timezone.now() - timedelta(seconds=1))
    with django_capture_on_commit_callbacks(execute=True):
        assert campaigns_finish_expired() == 1
        assert campaigns_finish_expired() == 0
    from hits import events

    with django_capture_on_commit_callbacks(execute=True):
        events.job_for_finish(campaign=Campaign.objects.get(pk=campaign.pk))  # fired again
        assert campaign_finish(campaign=campaign) is False
    assert RobotJob.objects.filter(client=robot[0]).count() == 1


def test_no_spec_no_job(robot_api, django_capture_on_commit_callbacks):
    campaign = create(robot_api)
    with django_capture_on_commit_callbacks(execute=True):
        robot_api.post(f"/api/v1/campaigns/{campaign.pk}/finish/")
    assert not RobotJob.objects.exists()


@pytest.mark.parametrize(
    "spec", [{"kind": "teleport"}, {"kind": "generic", "payload": "x"}, {"kind": "generic", "x": 1}]
)
def test_a_bad_on_finish_job_is_a_400_naming_it(robot_api, spec):
    response = robot_api.post("/api/v1/campaigns/", body(on_finish_job=spec), format="json")
    assert response.status_code == 400
    assert list(response.json()) == ["on_finish_job"]
    assert not Campaign.objects.exists()


def test_a_lost_enqueue_is_recovered_by_the_sweep_once(robot, robot_api):
    from robots.jobs.services import jobs_dispatch_fired

    campaign = create(robot_api, on_finish_job=BUILD)
    assert campaign_finish(campaign=campaign)  # on_commit callbacks do not run here
    assert not RobotJob.objects.exists()
    assert jobs_dispatch_fired() == 1
    assert jobs_dispatch_fired() == 0
    assert RobotJob.objects.get().key == f"campaign:{campaign.pk}:finished"
