"""Admin actions that change nothing say why, as a warning, not as a green success."""

from __future__ import annotations

import pytest
from django.contrib import messages as django_messages
from django.test import Client
from django.utils import timezone

from hits.models import Assignment
from tests.factories import UserFactory
from tests.hits.factories import AssignmentFactory, CampaignFactory, HITFactory

pytestmark = pytest.mark.django_db


@pytest.fixture
def desk(requester) -> Client:
    client = Client()
    client.force_login(requester)
    return client


def act(client, url, name, objects, **extra):
    data = {"action": name, "_selected_action": [o.pk for o in objects], "index": 0, **extra}
    response = client.post(url, data, follow=True)
    return [(m.level, m.message) for m in response.context["messages"]]


def submitted(campaign, username):
    return AssignmentFactory(
        hit=HITFactory(campaign=campaign),
        worker=UserFactory(username=username),
        status=Assignment.Status.SUBMITTED,
        answer={"value": "yes"},
        submitted_at=timezone.now(),
    )


def test_publishing_an_already_published_campaign_says_so(desk, requester):
    live = CampaignFactory(owner_user=requester, title="Live one")
    HITFactory(campaign=live)
    shown = act(desk, "/admin/hits/campaign/", "publish", [live])
    assert shown == [(django_messages.WARNING, "Not published: “Live one” is published.")]


def test_pausing_a_draft_says_why_nothing_happened(desk, requester):
    draft = CampaignFactory(owner_user=requester, title="Sketch", status="draft")
    shown = act(desk, "/admin/hits/campaign/", "pause", [draft])
    assert shown == [(django_messages.WARNING, "Not paused: “Sketch” is draft.")]


def test_a_real_change_is_still_a_success(desk, requester):
    live = CampaignFactory(owner_user=requester, title="Live one")
    shown = act(desk, "/admin/hits/campaign/", "pause", [live])
    assert shown == [(django_messages.SUCCESS, "Paused 1 campaign(s).")]


def test_no_bonus_paid_is_a_warning(desk, requester):
    returned = AssignmentFactory(
        hit=HITFactory(campaign=CampaignFactory(owner_user=requester)),
        status=Assignment.Status.RETURNED,
    )
    shown = act(
        desk,
        "/admin/hits/assignment/",
        "bonus_selected",
        [returned],
        apply="Apply",
        amount="0.50",
        reason="x",
    )
    assert shown[0] == (django_messages.WARNING, "Paid 0 bonus(es).")
    assert shown[1][0] == django_messages.WARNING and "No bonus" in shown[1][1]


def test_blocking_an_already_blocked_worker_says_so(desk, requester):
    sub = submitted(CampaignFactory(owner_user=requester), "spammy")
    first = act(
        desk, "/admin/hits/assignment/", "block_workers", [sub], apply="Apply", reason="spam"
    )
    assert first[0][0] == django_messages.SUCCESS
    again = act(
        desk, "/admin/hits/assignment/", "block_workers", [sub], apply="Apply", reason="spam"
    )
    assert again == [(django_messages.WARNING, "No new block: these workers were already blocked.")]
