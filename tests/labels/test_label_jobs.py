"""A label request's ``on_accept_job``: validated when the request is made (a 400 naming
the field, nothing stored), dispatched once when the label is accepted (through
``jobs.create`` by name, after the commit), for the requesting robot only."""

from __future__ import annotations

import json

import pytest
from rest_framework.test import APIClient

from crowdplatform.core.jobspec import JOB_KINDS
from crowdplatform.labels import events
from crowdplatform.labels.models import Label
from robots.jobs.models import RobotJob
from tests.factories import robot_with_token
from tests.labels.factories import game_session, label_request, png_bytes, record, stored_image

pytestmark = pytest.mark.django_db

SORT = {"kind": "sort_bottle", "payload": {"bottle": "bottle3"}}


def accept(label: Label, attribute: str = "hard"):
    session = game_session(label.group)
    return record(label, attribute, session)


def test_the_job_kinds_are_the_robot_jobs_kinds():
    assert set(JOB_KINDS) == set(RobotJob.Kind.values)


def test_an_accepted_label_makes_one_job_with_the_answer(
    robot, group, django_capture_on_commit_callbacks
):
    client, _ = robot
    label = label_request(client, group, min_matches=1, on_accept_job=SORT)
    with django_capture_on_commit_callbacks(execute=True):
        outcome = accept(label)
    assert outcome.accepted
    job = RobotJob.objects.get(client=client)
    assert (job.kind, job.key, job.status) == (
        "sort_bottle",
        f"label:{label.pk}:accepted",
        "pending",
    )
    assert job.payload["bottle"] == "bottle3"
    assert job.payload["label"]["id"] == label.pk and job.payload["label"]["attribute"] == "hard"
    assert job.source == f"label:{label.pk}"


def test_the_trigger_firing_twice_makes_one_job(robot, group, django_capture_on_commit_callbacks):
    client, _ = robot
    label = label_request(client, group, min_matches=1, on_accept_job=SORT)
    with django_capture_on_commit_callbacks(execute=True):
        accept(label)
    label.refresh_from_db()
    with django_capture_on_commit_callbacks(execute=True) as callbacks:
        events.job_for_acceptance(label=label)  # a redelivered acceptance
        events.job_for_acceptance(label=label)
    assert len(callbacks) == 2
    assert RobotJob.objects.filter(client=client).count() == 1


def test_no_job_before_acceptance_nor_without_a_spec(
    robot, group, django_capture_on_commit_callbacks
):
    client, _ = robot
    waiting = label_request(client, group, min_matches=3, on_accept_job=SORT)
    plain = label_request(client, group, min_matches=1)
    with django_capture_on_commit_callbacks(execute=True):
        accept(waiting)
        accept(plain)
    assert not RobotJob.objects.exists()


def test_the_batch_path_of_the_game_dispatches_it_too(
    robot, group, django_capture_on_commit_callbacks
):
    from crowdplatform.labels.services.matches import MatchClaim, matches_record

    client, _ = robot
    # one trusted player's match accepts it (two from one player would count once)
    label = label_request(client, group, min_matches=1, on_accept_job=SORT)
    session = game_session(group)
    hard = group.attributes.get(name="hard")
    claims = [MatchClaim(label.pk, hard.pk, "a0")]
    with django_capture_on_commit_callbacks(execute=True):
        outcome = matches_record(player=session.player, game_session=session, claims=claims)
    assert outcome.accepted == [label.pk]
    assert RobotJob.objects.get(client=client).payload["label"]["attribute"] == "hard"


def test_a_stranger_robot_cannot_see_or_claim_the_triggered_job(
    robot, group, other_robot_api, robot_api, django_capture_on_commit_callbacks
):
    client, _ = robot
    label = label_request(client, group, min_matches=1, on_accept_job=SORT)
    with django_capture_on_commit_callbacks(execute=True):
        accept(label)
    job = RobotJob.objects.get(client=client)
    assert other_robot_api.get("/api/v1/robot-jobs/").json()["results"] == []
    assert other_robot_api.get(f"/api/v1/robot-jobs/{job.pk}/").status_code == 404
    claimed = other_robot_api.post(
        "/api/v1/robot-jobs/claim/", {"claim_id": "thief-1", "limit": 5}, format="json"
    )
    assert claimed.status_code == 200 and claimed.json()["jobs"] == []
    job.refresh_from_db()
    assert job.status == "pending"
    mine = robot_api.post("/api/v1/robot-jobs/claim/", {"claim_id": "own-1"}, format="json")
    assert [j["id"] for j in mine.json()["jobs"]] == [job.pk]


@pytest.mark.parametrize(
    "spec, words",
    [
        ({"kind": "fly_away"}, "kind"),
        ({"payload": {}}, "kind"),
        ({"kind": "sort_bottle", "payload": [1]}, "payload"),
        ({"kind": "sort_bottle", "payload": {"label": 1}}, "filled in by the platform"),
        ({"kind": "sort_bottle", "when": "now"}, "Unknown key"),
        ("not json", "JSON object"),
        ([1, 2], "JSON object"),
    ],
)
def test_a_bad_on_accept_job_is_a_400_naming_it_and_nothing_is_stored(
    robot, robot_api, group, spec, words
):
    client, _ = robot
    image = stored_image(client)
    body = {"attribute_group": group.name, "bbox": [0, 0, 8, 8], "image_id": image.pk}
    body["on_accept_job"] = spec
    response = robot_api.post("/api/v1/label-requests/", body, format="json")
    assert response.status_code == 400, response.json()
    assert list(response.json()) == ["on_accept_job"]
    assert words in response.json()["on_accept_job"][0]
    assert not Label.objects.filter(owner=client).exists()


def test_a_multipart_request_carries_the_spec_as_json_text(robot, robot_api, group):
    from django.core.files.uploadedfile import SimpleUploadedFile

    upload = SimpleUploadedFile("view.png", png_bytes(32, 32), "image/png")
    response = robot_api.post(
        "/api/v1/label-requests/",
        {
            "attribute_group": group.name,
            "bbox": "0,0,8,8",
            "image": upload,
            "on_accept_job": json.dumps(SORT),
        },
        format="multipart",
    )
    assert response.status_code == 201, response.json()
    assert response.json()["on_accept_job"] == SORT
    assert Label.objects.get(pk=response.json()["id"]).on_accept_job == SORT


def test_the_sdk_sends_on_accept_job():
    """The SDK puts the spec into the JSON body as an object (no server needed)."""
    from robots.client import Client

    sent = {}

    class Recorder(Client):
        def request(self, method, path, **kwargs):
            sent.update(kwargs)
            return {"id": 1}

    Recorder("http://platform.invalid", "t").request_label(
        attribute_group="stiffness", bbox=[0, 0, 4, 4], image_id=3, on_accept_job=SORT
    )
    assert sent["json"]["on_accept_job"] == SORT


def test_another_robots_token_sees_no_on_accept_job_of_mine(robot, group):
    client, _ = robot
    label = label_request(client, group, on_accept_job=SORT)
    _, other = robot_with_token(name="robot-c")
    api = APIClient()
    api.credentials(HTTP_AUTHORIZATION=f"Token {other}")
    assert api.get(f"/api/v1/label-requests/{label.pk}/").status_code == 404


def test_a_lost_enqueue_is_recovered_by_the_sweep_once(robot, group):
    from robots.jobs.services import jobs_dispatch_fired

    client, _ = robot
    label = label_request(client, group, min_matches=1, on_accept_job=SORT)
    old = label_request(client, group, min_matches=1, on_accept_job=SORT)
    accept(label)  # the on_commit enqueue never runs here: as if the broker were down
    accept(old)
    Label.objects.filter(pk=old.pk).update(accepted_at=label.created_at.replace(year=2000))
    assert not RobotJob.objects.exists()
    assert jobs_dispatch_fired() == 1  # the one accepted within the look-back
    assert jobs_dispatch_fired() == 0
    job = RobotJob.objects.get()
    assert job.key == f"label:{label.pk}:accepted" and job.payload["label"]["attribute"] == "hard"
