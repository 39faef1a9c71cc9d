"""Mechanical Turk compatibility: the ExternalQuestion page (preview, accept, submit, the
auto-posted externalSubmit form) and ``mturk_publish`` against botocore's Stubber."""

from __future__ import annotations

import json
import re
from datetime import timedelta

import boto3
import pytest
from botocore.stub import Stubber
from django.contrib.auth import get_user_model
from django.core.management import CommandError, call_command
from django.test import Client
from django.utils import timezone

from hits import mturk
from hits.models import HIT, Assignment
from tests.hits.factories import CampaignFactory, HITFactory

pytestmark = pytest.mark.django_db
TURK = "https://workersandbox.mturk.com"


def external(hit, **params) -> str:
    query = "&".join(f"{k}={v}" for k, v in params.items())
    return f"/hits/external/{hit.pk}/" + (f"?{query}" if query else "")


def test_preview_shows_the_task_with_inputs_disabled_and_no_assignment():
    hit = HITFactory(payload={"question": "Is this a mug?"}, mturk_hit_id="3X")
    response = Client().get(
        external(hit, assignmentId="ASSIGNMENT_ID_NOT_AVAILABLE", hitId="3X", turkSubmitTo=TURK)
    )
    body = response.content.decode()
    assert response.status_code == 200
    assert "Is this a mug?" in body and 'data-preview="1"' in body
    assert 'id="hit-submit" class="button" disabled' in body
    assert "X-Frame-Options" not in response.headers  # MTurk frames the page
    assert not Assignment.objects.exists()
    assert (
        Client().post(external(hit, assignmentId="ASSIGNMENT_ID_NOT_AVAILABLE")).status_code == 400
    )


def test_accept_submit_and_autopost_to_turk_submit_to():
    hit = HITFactory(mturk_hit_id="3HITID")
    params = {
        "assignmentId": "ASG1",
        "hitId": "3HITID",
        "workerId": "A1WORKER",
        "turkSubmitTo": TURK,
    }
    browser = Client(enforce_csrf_checks=True)  # inside MTurk's iframe there is no CSRF cookie
    page = browser.get(external(hit, **params))
    body = page.content.decode()
    assert page.status_code == 200 and 'data-preview="0"' in body
    worker = get_user_model().objects.get(username="mturk:A1WORKER")
    assert not worker.has_usable_password()
    assignment = Assignment.objects.get(hit=hit, worker=worker)
    assert (assignment.status, assignment.mturk_assignment_id) == ("accepted", "ASG1")
    action = re.search(r'<form method="post" action="([^"]+)" id="hit-form">', body).group(1)
    assert action == external(hit, **params).replace("&", "&amp;")

    bad = browser.post(action.replace("&amp;", "&"), {"answer": '{"value": "perhaps"}'})
    assert bad.status_code == 400 and "value: answer yes or no" in bad.content.decode()

    done = browser.post(action.replace("&amp;", "&"), {"answer": '{"value": "yes"}'})
    body = done.content.decode()
    assert done.status_code == 200
    assert f'action="{TURK}/mturk/externalSubmit"' in body
    assert '<input type="hidden" name="assignmentId" value="ASG1">' in body
    assert 'document.getElementById("mturk-submit").submit()' in body
    assignment.refresh_from_db()
    assert assignment.status == "submitted" and assignment.answer["value"] == "yes"
    again = browser.get(external(hit, **params))
    assert again.status_code == 409 and "submitted" in again.content.decode()


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"turkSubmitTo": "https://evil.example"}, "turkSubmitTo"),
        ({"turkSubmitTo": "https://www.mturk.com@evil.example"}, "turkSubmitTo"),
        ({"turkSubmitTo": "https://www.mturk.com.evil.example"}, "turkSubmitTo"),
        ({"turkSubmitTo": "http://www.mturk.com"}, "turkSubmitTo"),
        ({"turkSubmitTo": "javascript:alert(1)//www.mturk.com"}, "turkSubmitTo"),
        ({"workerId": ""}, "workerId"),
        ({"workerId": "W<script>"}, "workerId"),
        ({"hitId": "OTHER"}, "another HIT"),
        ({"hitId": ""}, "not open on Mechanical Turk"),
    ],
)
def test_bad_parameters_are_refused(params, message):
    hit = HITFactory(mturk_hit_id="3HITID")
    good = {"assignmentId": "A", "workerId": "W", "turkSubmitTo": TURK, "hitId": "3HITID"}
    response = Client().get(external(hit, **{**good, **params}))
    assert response.status_code == 400 and message in response.content.decode()
    assert not Assignment.objects.exists()


def test_a_hit_not_published_on_mturk_is_not_found_here():
    """The page needs no login: other HITs (drafts, other owners') are neither shown nor
    accepted through it."""
    hit = HITFactory(payload={"question": "Secret draft?"})  # no MTurk id
    for params in (
        {"assignmentId": "ASSIGNMENT_ID_NOT_AVAILABLE"},
        {},
        {"assignmentId": "A", "workerId": "W1", "turkSubmitTo": TURK, "hitId": "3ANY"},
    ):
        response = Client().get(external(hit, **params))
        assert response.status_code == 404, params
        assert "Secret draft?" not in response.content.decode()
    assert Client().post(external(hit, assignmentId="A", workerId="W1")).status_code == 404
    assert not Assignment.objects.exists()
    assert not get_user_model().objects.filter(username="mturk:W1").exists()


def test_refusals_are_shown_in_the_frame():
    hit = HITFactory(campaign=CampaignFactory(status="paused"), mturk_hit_id="X")
    response = Client().get(
        external(hit, assignmentId="A", workerId="W1", turkSubmitTo=TURK, hitId="X")
    )
    assert response.status_code == 409 and "paused" in response.content.decode()


# ---------------------------------------------------------------- mturk_publish + Stubber


@pytest.fixture
def stubbed(monkeypatch):
    monkeypatch.setenv("AWS_ACCESS_KEY_ID", "testing")
    monkeypatch.setenv("AWS_SECRET_ACCESS_KEY", "testing")
    client = boto3.client("mturk", region_name="us-east-1", endpoint_url=mturk.ENDPOINTS[True])
    stubber = Stubber(client)
    chosen = {}

    def fake_client(*, sandbox):
        chosen["sandbox"] = sandbox
        return client

    monkeypatch.setattr(mturk, "mturk_client", fake_client)
    with stubber:
        yield stubber, chosen
    stubber.assert_no_pending_responses()


def test_mturk_publish_creates_external_question_hits(stubbed, capsys):
    stubber, chosen = stubbed
    campaign = CampaignFactory(
        title="Yes or no",
        assignments_per_hit=3,
        expires_at=timezone.now() + timedelta(days=2),
    )
    hits = [HITFactory(campaign=campaign) for _ in range(2)]
    for hit, mturk_id in zip(hits, ("3AAA", "3BBB"), strict=True):
        url = f"https://crowd.example.org/hits/external/{hit.pk}/"
        stubber.add_response(
            "create_hit",
            {"HIT": {"HITId": mturk_id, "HITTypeId": "TYPE1"}},
            expected_params={
                "MaxAssignments": 3,
                "AutoApprovalDelayInSeconds": 3 * 86400,
                "LifetimeInSeconds": pytest.approx(2 * 86400, abs=60),
                "AssignmentDurationInSeconds": 600,
                "Reward": "0.10",
                "Title": "Yes or no",
                "Keywords": "crowdplatform, yesno",
                "Description": campaign.description,
                "Question": mturk.external_question_xml(url),
                "RequesterAnnotation": f"crowdplatform campaign {campaign.pk} hit {hit.pk}",
                "UniqueRequestToken": f"crowdplatform-hit-{hit.pk}",
            },
        )
    call_command(
        "mturk_publish", str(campaign.pk), "--sandbox", "--base-url", "https://crowd.example.org/"
    )
    assert chosen == {"sandbox": True}
    assert dict(HIT.objects.values_list("pk", "mturk_hit_id")) == {
        hits[0].pk: "3AAA",
        hits[1].pk: "3BBB",
    }
    out = capsys.readouterr().out
    assert "Created 2 HIT(s) on MTurk sandbox" in out
    assert "<ExternalURL>https://crowd.example.org/hits/external/" in mturk.external_question_xml(
        f"https://crowd.example.org/hits/external/{hits[0].pk}/"
    )
    # again: nothing left to create, no call made
    call_command(
        "mturk_publish", str(campaign.pk), "--sandbox", "--base-url", "https://crowd.example.org"
    )
    assert "Created 0 HIT(s)" in capsys.readouterr().out


def test_mturk_publish_stops_on_an_error_and_keeps_what_was_created(stubbed):
    stubber, _ = stubbed
    campaign = CampaignFactory()
    first, second = HITFactory(campaign=campaign), HITFactory(campaign=campaign)
    stubber.add_response("create_hit", {"HIT": {"HITId": "3OK"}})
    stubber.add_client_error(
        "create_hit", service_error_code="ServiceUnavailable", service_message="try later"
    )
    with pytest.raises(CommandError, match="1 HIT\\(s\\) are on MTurk"):
        call_command("mturk_publish", str(campaign.pk), "--base-url", "https://crowd.example.org")
    assert HIT.objects.get(pk=first.pk).mturk_hit_id == "3OK"
    assert HIT.objects.get(pk=second.pk).mturk_hit_id == ""


@pytest.mark.parametrize(
    ("status", "base_url", "message"),
    [
        ("draft", "https://crowd.example.org", "publish it first"),
        ("published", "http://crowd.example.org", "https://"),
    ],
)
def test_mturk_publish_refuses_unpublished_or_plain_http(stubbed, status, base_url, message):
    campaign = CampaignFactory(status=status)
    HITFactory(campaign=campaign)
    with pytest.raises(CommandError, match=message):
        call_command("mturk_publish", str(campaign.pk), "--base-url", base_url)


def test_real_client_points_at_the_sandbox(monkeypatch):
    monkeypatch.setenv("AWS_ACCESS_KEY_ID", "testing")
    monkeypatch.setenv("AWS_SECRET_ACCESS_KEY", "testing")
    assert mturk.mturk_client(sandbox=True).meta.endpoint_url == mturk.ENDPOINTS[True]
    assert mturk.mturk_client(sandbox=False).meta.endpoint_url == mturk.ENDPOINTS[False]


def test_answers_posted_to_turk_are_json():
    hit = HITFactory(mturk_hit_id="3J")
    params = {"assignmentId": "ASG9", "workerId": "W9", "turkSubmitTo": TURK, "hitId": "3J"}
    Client().get(external(hit, **params))
    done = Client().post(external(hit, **params), {"answer": json.dumps({"value": "no"})})
    value = re.search(r'name="answer" value="([^"]+)"', done.content.decode()).group(1)
    assert json.loads(value.replace("&quot;", '"')) == {"value": "no", "comment": ""}
