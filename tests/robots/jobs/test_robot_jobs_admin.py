"""Robot jobs in the requester's admin: their robots' jobs with the outcome, nobody else's;
dispatching a job and cancelling one go through the services."""

from __future__ import annotations

import json

import pytest
from django.test import Client

from crowdplatform.accounts.services import robot_client_create
from crowdplatform.webhooks.models import WebhookDelivery
from robots.jobs.models import RobotJob
from robots.jobs.services import job_claim, job_finish
from tests.hits.factories import requester_user
from tests.robots.jobs.factories import job

pytestmark = pytest.mark.django_db
URL = "/admin/jobs/robotjob/"


@pytest.fixture
def desk():
    """Requester A with a robot that finished a job, requester B with one of their own."""
    ann, bob = requester_user("ann"), requester_user("bob")
    arm, _ = robot_client_create(name="ann-arm", owner=ann)
    arm.webhook_url = "https://ann.example.org/hook"
    arm.save(update_fields=["webhook_url"])
    other, _ = robot_client_create(name="bob-arm", owner=bob)
    built = job(arm, payload={"class_name": "house"})
    job_claim(client=arm, claim_id="c")
    job_finish(client=arm, job_id=built.pk, status="done", outcome={"placed": 17, "knocked": 2})
    secret = job(other, payload={"class_name": "bobs-secret-class"})
    browser = Client()
    browser.force_login(ann)
    return {"browser": browser, "arm": arm, "built": built, "secret": secret}


def test_a_requester_sees_their_robots_outcomes_and_nobody_elses_jobs(desk):
    browser = desk["browser"]
    listing = browser.get(URL).content.decode()
    assert "ann-arm" in listing and "bob-arm" not in listing
    assert "&quot;placed&quot;: 17" in listing or '"placed": 17' in listing
    page = browser.get(f"{URL}{desk['built'].pk}/change/")
    assert page.status_code == 200
    text = page.content.decode()
    assert "knocked" in text and "house" in text
    assert browser.get(f"{URL}{desk['secret'].pk}/change/").status_code in (302, 404)


def test_a_requester_dispatches_a_job_to_their_robot_with_its_webhook(desk):
    browser = desk["browser"]
    arm = desk["arm"]
    form = browser.get(f"{URL}add/").content.decode()
    assert "ann-arm" in form and "bob-arm" not in form
    body = {"client": arm.pk, "kind": "grasp_object", "key": "", "payload": '{"object": 3}'}
    response = browser.post(f"{URL}add/", body)
    assert response.status_code == 302, response.content.decode()[:2000]
    made = RobotJob.objects.get(kind="grasp_object")
    assert (made.client, made.payload, made.source, made.status) == (
        arm,
        {"object": 3},
        "admin",
        "pending",
    )
    delivery = WebhookDelivery.objects.get(subject=f"robot_job:{made.pk}")
    assert json.loads(delivery.body)["robot_job"]["payload"] == {"object": 3}

    reused = browser.post(f"{URL}add/", {**body, "key": made.key})
    assert reused.status_code == 200 and "already" in reused.content.decode()
    not_an_object = browser.post(f"{URL}add/", {**body, "payload": "[1, 2]"})
    assert not_an_object.status_code == 200
    assert RobotJob.objects.filter(kind="grasp_object").count() == 1


def test_cancelling_in_the_admin_stops_unfinished_jobs_only(desk):
    browser = desk["browser"]
    waiting = job(desk["arm"])
    response = browser.post(
        URL,
        {"action": "cancel", "_selected_action": [waiting.pk, desk["built"].pk]},
        follow=True,
    )
    assert "1 job(s) cancelled" in response.content.decode()
    statuses = dict(RobotJob.objects.values_list("pk", "status"))
    assert statuses[waiting.pk] == "cancelled" and statuses[desk["built"].pk] == "done"
    assert statuses[desk["secret"].pk] == "pending"
