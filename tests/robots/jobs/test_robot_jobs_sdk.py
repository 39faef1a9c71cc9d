"""The SDK's robot-job calls against a real HTTP server: poll, claim, report, and a retried
claim or outcome that changes nothing."""

from __future__ import annotations

from unittest import mock

import pytest
import requests

from crowdplatform.accounts.services import robot_token_issue
from robots.client import Client, CrowdPlatformError
from robots.jobs.models import RobotJob
from tests.factories import RobotClientFactory
from tests.robots.jobs.factories import job

pytestmark = pytest.mark.django_db(transaction=True)


@pytest.fixture
def arm():
    return RobotClientFactory(name="sdk-arm")


@pytest.fixture
def sdk(live_server, arm):
    robot = Client(live_server.url, robot_token_issue(client=arm))
    yield robot
    robot.session.close()  # no kept-alive connection (and server thread) outlives the test


def test_a_robot_works_through_its_queue_with_the_sdk(sdk, arm):
    first = job(arm, payload={"grid": [2] * 81})
    second = job(arm, kind="sort_bottle", payload={"bottle": 4})
    assert [j["id"] for j in sdk.robot_jobs(status="pending")] == [first.pk, second.pk]

    claimed = sdk.claim_job(lease_seconds=60)
    assert claimed is not None and claimed["id"] == first.pk and claimed["status"] == "claimed"
    running = sdk.report_progress(claimed, {"placed": 40, "of": 81})
    assert running["status"] == "running" and running["progress"] == {"placed": 40, "of": 81}
    done = sdk.report_outcome(claimed, "done", {"placed": 81, "success": True})
    assert done["status"] == "done"
    assert sdk.report_outcome(claimed, "done", {"placed": 81, "success": True}) == done
    with pytest.raises(CrowdPlatformError) as excinfo:
        sdk.report_outcome(claimed, "failed", {"why": "changed my mind"})
    assert excinfo.value.status == 409 and excinfo.value.payload["code"] == "outcome_conflict"

    assert [j["id"] for j in sdk.claim_jobs(limit=5, kinds=["sort_bottle"])] == [second.pk]
    assert sdk.claim_job() is None
    assert sdk.robot_job(first.pk)["outcome"] == {"placed": 81, "success": True}


def test_a_claim_whose_answer_is_lost_is_retried_with_the_same_claim_id(sdk, arm):
    first, second = job(arm), job(arm)
    real = requests.Session.request
    calls: list[dict] = []

    def lose_the_first_answer(self, method, url, **kwargs):
        response = real(self, method, url, **kwargs)
        calls.append(kwargs.get("json") or {})
        if len(calls) == 1:
            raise requests.ConnectionError("the answer was lost")
        return response

    with (
        mock.patch.object(requests.Session, "request", lose_the_first_answer),
        mock.patch("robots.client.time.sleep"),
    ):
        jobs = sdk.claim_jobs()
    assert len(calls) == 2 and calls[0]["claim_id"] == calls[1]["claim_id"]
    assert [j["id"] for j in jobs] == [first.pk]
    assert RobotJob.objects.get(pk=second.pk).status == "pending"
