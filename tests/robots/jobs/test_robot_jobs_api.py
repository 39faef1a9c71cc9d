"""The robot-job API: a robot polls, claims, reports; nobody else sees or touches its jobs."""

from __future__ import annotations

import pytest
from drf_spectacular.generators import SchemaGenerator

from robots.jobs.models import RobotJob
from tests.robots.jobs.factories import job

pytestmark = pytest.mark.django_db
S = RobotJob.Status
BASE = "/api/v1/robot-jobs/"


@pytest.fixture
def arm(robot):
    return robot[0]


def _ids(response) -> list[int]:
    assert response.status_code == 200, response.content
    return [row["id"] for row in response.json()["results"]]


def test_a_robot_polls_its_pending_jobs_oldest_first(arm, robot_api):
    first, second, done = job(arm), job(arm, kind="sort_bottle"), job(arm)
    robot_api.post(BASE + "claim/", {"claim_id": "a"}, format="json")  # takes `first`
    assert _ids(robot_api.get(BASE)) == [first.pk, second.pk, done.pk]
    assert _ids(robot_api.get(BASE, {"status": "pending"})) == [second.pk, done.pk]
    assert _ids(robot_api.get(BASE, {"status": "pending", "kind": "sort_bottle"})) == [second.pk]
    response = robot_api.get(BASE, {"status": "waiting"})
    assert response.status_code == 400 and "status" in response.json()
    row = robot_api.get(f"{BASE}{first.pk}/").json()
    assert row["status"] == "claimed" and row["claim_id"] == "a" and row["attempts"] == 1
    assert row["payload"] == first.payload


def test_a_claim_over_the_api_is_idempotent_and_bounded(arm, robot_api, settings):
    first, second = job(arm), job(arm)
    body = {"claim_id": "3f2b-claim", "lease_seconds": 120}
    one = robot_api.post(BASE + "claim/", body, format="json")
    assert one.status_code == 200, one.content
    assert [j["id"] for j in one.json()["jobs"]] == [first.pk]
    again = robot_api.post(BASE + "claim/", body, format="json")
    assert again.json() == one.json()
    assert RobotJob.objects.get(pk=second.pk).status == S.PENDING

    refused = {
        "unknown field": {"claim_id": "b", "lease": 10},
        "bad claim id": {"claim_id": "has spaces"},
        "lease too long": {
            "claim_id": "c",
            "lease_seconds": settings.ROBOT_JOB_MAX_LEASE_SECONDS + 1,
        },
        "no claim id": {},
        "too many": {"claim_id": "d", "limit": 1000},
        "unknown kind": {"claim_id": "e", "kinds": ["dance"]},
    }
    for why, bad in refused.items():
        response = robot_api.post(BASE + "claim/", bad, format="json")
        assert response.status_code == 400, why
    assert RobotJob.objects.get(pk=second.pk).status == S.PENDING
    empty = robot_api.post(BASE + "claim/", {"claim_id": "f", "kinds": ["generic"]}, format="json")
    assert empty.status_code == 200 and empty.json()["jobs"] == []


def test_progress_and_outcome_over_the_api(arm, robot_api):
    made = job(arm)
    claim = robot_api.post(BASE + "claim/", {"claim_id": "run-1"}, format="json").json()
    assert claim["jobs"][0]["id"] == made.pk
    url = f"{BASE}{made.pk}/"
    progress = robot_api.post(
        url + "progress/", {"claim_id": "run-1", "progress": {"placed": 4}}, format="json"
    )
    assert progress.status_code == 200 and progress.json()["status"] == "running"
    bad = robot_api.post(url + "progress/", {"progress": [1, 2]}, format="json")
    assert bad.status_code == 400 and "progress" in bad.json()

    outcome = {"status": "done", "outcome": {"placed": 12, "success": True}, "claim_id": "run-1"}
    first = robot_api.post(url + "outcome/", outcome, format="json")
    assert first.status_code == 200 and first.json()["outcome"] == outcome["outcome"]
    again = robot_api.post(url + "outcome/", outcome, format="json")
    assert again.status_code == 200 and again.json() == first.json()
    other = robot_api.post(url + "outcome/", {**outcome, "outcome": {"placed": 3}}, format="json")
    assert other.status_code == 409
    assert other.json()["code"] == "outcome_conflict" and other.json()["status"] == "done"
    assert RobotJob.objects.get(pk=made.pk).outcome == outcome["outcome"]
    typo = robot_api.post(url + "outcome/", {**outcome, "result": {}}, format="json")
    assert typo.status_code == 400 and "result" in typo.json()


def test_a_report_from_a_lost_claim_is_a_409(arm, robot_api):
    made = job(arm)
    robot_api.post(BASE + "claim/", {"claim_id": "mine"}, format="json")
    response = robot_api.post(
        f"{BASE}{made.pk}/outcome/", {"claim_id": "not-mine", "status": "done"}, format="json"
    )
    assert response.status_code == 409 and response.json()["code"] == "lease_lost"
    assert RobotJob.objects.get(pk=made.pk).status == S.CLAIMED


def test_another_robots_jobs_are_404_and_stay_unchanged(arm, robot_api, other_robot_api):
    made = job(arm)
    robot_api.post(BASE + "claim/", {"claim_id": "a-claim"}, format="json")
    before = RobotJob.objects.filter(pk=made.pk).values().get()
    url = f"{BASE}{made.pk}/"
    calls = [
        ("get", url, None),
        ("post", url + "progress/", {"progress": {"x": 1}}),
        ("post", url + "outcome/", {"status": "failed", "outcome": {}}),
    ]
    for method, path, body in calls:
        response = getattr(other_robot_api, method)(path, body, format="json")
        assert response.status_code == 404, (path, response.content)
        assert response.json() == {"detail": "Not found."}
    assert other_robot_api.get(BASE).json()["results"] == []
    claimed = other_robot_api.post(BASE + "claim/", {"claim_id": "a-claim"}, format="json")
    assert claimed.json()["jobs"] == []  # the same claim id names nothing of robot-a's
    assert RobotJob.objects.filter(pk=made.pk).values().get() == before


def test_people_and_anonymous_callers_are_refused(arm, worker_client, anon_client):
    made = job(arm)
    paths = [
        ("get", BASE),
        ("get", f"{BASE}{made.pk}/"),
        ("post", BASE + "claim/"),
        ("post", f"{BASE}{made.pk}/progress/"),
        ("post", f"{BASE}{made.pk}/outcome/"),
    ]
    for method, path in paths:
        body = {"claim_id": "x", "status": "done", "progress": {}}
        as_worker = getattr(worker_client, method)(path, body, format="json")
        assert as_worker.status_code == 403, path
        assert "robot clients" in as_worker.json()["detail"]
        as_nobody = getattr(anon_client, method)(path, body, format="json")
        assert as_nobody.status_code == 401 and as_nobody["WWW-Authenticate"] == "Token"
    assert RobotJob.objects.get(pk=made.pk).status == S.PENDING


def test_the_schema_documents_every_status_of_the_robot_job_operations():
    paths = SchemaGenerator().get_schema(request=None, public=True)["paths"]
    # every operation also has the shared errors of crowdplatform.core.schema: 429 and
    # 503 everywhere, 404 for a paged list, 409 for a write, 413/415 with a body
    shared = {"429", "503"}
    body = {"409", "413", "415"}
    expected = {
        (BASE, "get"): {"200", "400", "401", "403", "404"} | shared,
        (BASE + "{id}/", "get"): {"200", "400", "401", "403", "404"} | shared,
        (BASE + "claim/", "post"): {"200", "400", "401", "403"} | body | shared,
        (BASE + "{id}/progress/", "post"): {"200", "400", "401", "403", "404"} | body | shared,
        (BASE + "{id}/outcome/", "post"): {"200", "400", "401", "403", "404"} | body | shared,
    }
    for (path, method), codes in expected.items():
        assert set(paths[path][method]["responses"]) == codes, (path, method)
