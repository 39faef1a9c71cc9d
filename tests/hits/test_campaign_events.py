"""Campaign events through the webhooks app: a robot client's campaign with a callback URL
is told of every submitted assignment and of its end, once each, signed with its own
secret; other robots never hear of it; no URL, no delivery."""

from __future__ import annotations

import json
from datetime import timedelta
from unittest import mock

import pytest
from django.utils import timezone
from standardwebhooks.webhooks import Webhook

from crowdplatform.webhooks.models import WebhookDelivery
from hits.models import Assignment, Campaign
from hits.services import (
    assignment_accept,
    assignment_submit,
    campaign_finish,
    campaigns_finish_expired,
)
from tests.factories import robot_with_token
from tests.hits.factories import CampaignFactory, HITFactory

pytestmark = pytest.mark.django_db


def campaign_body(**overrides):
    data = {
        "kind": "yesno",
        "title": "Is it a cup?",
        "reward": "0.05",
        "assignments_per_hit": 2,
        "assignment_duration_seconds": 600,
        "lifetime_seconds": 86400,
        "auto_approval_delay_seconds": 3600,
        "payloads": [{"question": "Cup?"}, {"question": "Mug?"}],
        "publish": True,
    }
    data.update(overrides)
    return data


def create(api, **overrides) -> Campaign:
    response = api.post("/api/v1/campaigns/", campaign_body(**overrides), format="json")
    assert response.status_code == 201, response.json()
    return Campaign.objects.get(pk=response.json()["id"])


def submit(campaign: Campaign, worker, value: str = "yes") -> Assignment:
    hit = campaign.hits.order_by("id").first()
    assignment = assignment_accept(hit=hit, worker=worker)
    return assignment_submit(assignment=assignment, answer={"value": value})


def verified(receiver, secret: str) -> list[dict]:
    """The bodies of the receiver, each checked against ``secret`` (Standard Webhooks)."""
    out = []
    for headers, body in receiver.requests:
        standard = {k.lower(): v for k, v in headers.items()}
        out.append(Webhook(secret.encode()).verify(body, standard))
    return out


def test_a_submitted_assignment_is_posted_once_with_the_campaign_and_its_progress(
    robot, robot_api, worker, webhook_receiver, django_capture_on_commit_callbacks
):
    client = robot[0]
    receiver = webhook_receiver()
    campaign = create(robot_api, callback_url=receiver.url)
    with django_capture_on_commit_callbacks(execute=True):
        assignment = submit(campaign, worker)

    delivery = WebhookDelivery.objects.get()
    assert (delivery.event, delivery.subject) == (
        "assignment.submitted",
        f"assignment:{assignment.pk}",
    )
    assert delivery.client == client and delivery.status == "delivered"
    [event] = verified(receiver, client.webhook_secret)
    assert event["event"] == "assignment.submitted"
    assert event["delivery_id"] == str(delivery.delivery_id)
    assert event["assignment"] == {
        "id": assignment.pk,
        "hit_id": assignment.hit_id,
        "worker_id": worker.pk,
        "is_gold": False,
        "submitted_at": assignment.submitted_at.isoformat(),
    }
    assert event["campaign"]["id"] == campaign.pk
    assert (event["campaign"]["title"], event["campaign"]["kind"]) == ("Is it a cup?", "yesno")
    assert event["campaign"]["status"] == "published"
    progress = event["campaign"]["progress"]
    assert (progress["hits"], progress["needed"], progress["submitted"]) == (2, 4, 1)
    assert worker.username not in receiver.requests[0][1].decode()  # ids, never names


def test_each_submission_is_one_delivery_and_a_refused_one_is_none(
    robot, robot_api, worker, stranger, webhook_receiver, django_capture_on_commit_callbacks
):
    receiver = webhook_receiver()
    campaign = create(robot_api, callback_url=receiver.url)
    with django_capture_on_commit_callbacks(execute=True):
        first = submit(campaign, worker)
        second = submit(campaign, stranger, value="no")
        with pytest.raises(Exception, match="submitted"):  # not active any more
            assignment_submit(assignment=first, answer={"value": "no"})
    assert sorted(WebhookDelivery.objects.values_list("subject", flat=True)) == sorted(
        [f"assignment:{first.pk}", f"assignment:{second.pk}"]
    )
    assert [e["assignment"]["id"] for e in receiver.events()] == [first.pk, second.pk]
    assert [e["campaign"]["progress"]["submitted"] for e in receiver.events()] == [1, 2]


def test_the_delivery_is_part_of_the_submission(robot, robot_api, worker, webhook_receiver):
    """If the delivery cannot be written, the submission does not happen either."""
    campaign = create(robot_api, callback_url=webhook_receiver().url)
    assignment = assignment_accept(hit=campaign.hits.first(), worker=worker)
    with (
        mock.patch("hits.events.delivery_create", side_effect=RuntimeError("outbox down")),
        pytest.raises(RuntimeError),
    ):
        assignment_submit(assignment=assignment, answer={"value": "yes"})
    assignment.refresh_from_db()
    assert assignment.status == "accepted" and assignment.answer is None
    assert not WebhookDelivery.objects.exists()


def test_finishing_is_posted_once_whoever_finishes(
    robot, robot_api, worker, webhook_receiver, django_capture_on_commit_callbacks
):
    client = robot[0]
    receiver = webhook_receiver()
    by_api = create(robot_api, callback_url=receiver.url)
    expiring = create(robot_api, callback_url=receiver.url, title="Short-lived")
    Campaign.objects.filter(pk=expiring.pk).update(expires_at=timezone.now() - timedelta(minutes=1))
    with django_capture_on_commit_callbacks(execute=True):
        submit(by_api, worker)
        finished = robot_api.post(f"/api/v1/campaigns/{by_api.pk}/finish/")
        assert finished.status_code == 200 and finished.json()["status"] == "finished"
        assert robot_api.post(f"/api/v1/campaigns/{by_api.pk}/finish/").status_code == 200
        assert campaign_finish(campaign=by_api) is False
        assert campaigns_finish_expired() == 1
        assert campaigns_finish_expired() == 0

    finishes = WebhookDelivery.objects.filter(event="campaign.finished")
    assert sorted(finishes.values_list("subject", flat=True)) == sorted(
        [f"campaign:{by_api.pk}", f"campaign:{expiring.pk}"]
    )
    told = [
        e for e in verified(receiver, client.webhook_secret) if e["event"] == "campaign.finished"
    ]
    assert [e["campaign"]["id"] for e in told] == [by_api.pk, expiring.pk]
    assert all(e["campaign"]["status"] == "finished" for e in told)
    assert told[0]["campaign"]["progress"]["submitted"] == 1
    assert told[1]["campaign"]["title"] == "Short-lived"


def test_stranger_robots_never_get_another_campaigns_events(
    robot, robot_api, worker, stranger, webhook_receiver, django_capture_on_commit_callbacks
):
    from rest_framework.test import APIClient

    other, raw = robot_with_token(name="robot-b")
    other_api = APIClient()
    other_api.credentials(HTTP_AUTHORIZATION=f"Token {raw}")
    mine, theirs = webhook_receiver(), webhook_receiver()
    a = create(robot_api, callback_url=mine.url, title="A's")
    b = create(other_api, callback_url=theirs.url, title="B's")
    with django_capture_on_commit_callbacks(execute=True):
        submit(a, worker)
        submit(b, stranger)
        robot_api.post(f"/api/v1/campaigns/{a.pk}/finish/")
        # B cannot finish (or even see) A's campaign, so it cannot trigger A's events
        assert other_api.post(f"/api/v1/campaigns/{a.pk}/finish/").status_code == 404

    mine_events = verified(mine, robot[0].webhook_secret)
    theirs_events = verified(theirs, other.webhook_secret)
    assert {e["campaign"]["id"] for e in mine_events} == {a.pk}
    assert {e["campaign"]["id"] for e in theirs_events} == {b.pk}
    assert [e["event"] for e in mine_events] == ["assignment.submitted", "campaign.finished"]
    assert [e["event"] for e in theirs_events] == ["assignment.submitted"]
    with pytest.raises(Exception, match="signature"):  # B's secret does not sign A's events
        verified(mine, other.webhook_secret)
    b_subjects = set(WebhookDelivery.objects.filter(client=other).values_list("subject", flat=True))
    assert b_subjects == {
        f"assignment:{pk}"
        for pk in Assignment.objects.filter(hit__campaign=b).values_list("pk", flat=True)
    }


def test_no_callback_url_or_a_requesters_campaign_no_delivery(
    robot_api, worker, stranger, django_capture_on_commit_callbacks
):
    silent = create(robot_api)
    admin_made = CampaignFactory(callback_url="http://127.0.0.1:9/never")  # no robot owner
    HITFactory(campaign=admin_made)
    with django_capture_on_commit_callbacks(execute=True):
        submit(silent, worker)
        submit(admin_made, stranger)
        campaign_finish(campaign=silent)
        campaign_finish(campaign=admin_made)
    assert not WebhookDelivery.objects.exists()


@pytest.mark.parametrize(
    ("url", "allow_private"),
    [("ftp://robot.example.org/hook", True), ("http://10.1.2.3/hook", False)],
    ids=["not-http", "private-host"],
)
def test_a_bad_callback_url_is_a_400_naming_it(robot_api, settings, url, allow_private):
    settings.WEBHOOK_ALLOW_PRIVATE_HOSTS = allow_private
    response = robot_api.post("/api/v1/campaigns/", campaign_body(callback_url=url), format="json")
    assert response.status_code == 400
    assert "callback_url" in response.json(), response.json()
    assert not Campaign.objects.exists()


def test_the_callback_url_is_shown_back(robot_api, webhook_receiver):
    url = webhook_receiver().url
    data = robot_api.post(
        "/api/v1/campaigns/", campaign_body(callback_url=url), format="json"
    ).json()
    assert data["callback_url"] == url
    assert robot_api.get(f"/api/v1/campaigns/{data['id']}/").json()["callback_url"] == url
    plain = robot_api.post("/api/v1/campaigns/", campaign_body(), format="json").json()
    assert plain["callback_url"] == ""


def test_a_gold_submission_says_it_is_gold(
    robot_api, worker, webhook_receiver, django_capture_on_commit_callbacks
):
    receiver = webhook_receiver()
    campaign = create(
        robot_api,
        callback_url=receiver.url,
        gold=[{"payload": {"question": "Is 2 even?"}, "answer": {"value": "yes"}}],
    )
    gold = campaign.hits.get(is_gold=True)
    with django_capture_on_commit_callbacks(execute=True):
        assignment = assignment_accept(hit=gold, worker=worker)
        assignment_submit(assignment=assignment, answer={"value": "yes"})
    [event] = receiver.events()
    assert event["assignment"]["is_gold"] is True and event["assignment"]["hit_id"] == gold.pk
    assert json.loads(WebhookDelivery.objects.get().body)["assignment"]["id"] == assignment.pk
    assert event["assignment"]["worker_id"] == worker.pk
