"""Creating a campaign in the admin: durations say how to type them and start from usual
values; the list shows progress where a laptop screen can see it."""

from __future__ import annotations

import re

import pytest
from django.test import Client

from hits.models import Campaign
from tests.hits.factories import CampaignFactory

pytestmark = pytest.mark.django_db

ADD = "/admin/hits/campaign/add/"


@pytest.fixture
def desk(requester) -> Client:
    client = Client()
    client.force_login(requester)
    return client


def test_the_add_form_starts_from_usual_durations_and_explains_the_format(desk):
    page = desk.get(ADD).content.decode()
    assert 'name="assignment_duration" value="00:20:00"' in page
    assert 'name="lifetime" value="7 00:00:00"' in page
    assert 'name="auto_approval_delay" value="3 00:00:00"' in page
    assert "e.g. 00:20:00 for 20 minutes" in page


def test_a_duration_in_words_is_refused_with_the_format(desk):
    response = desk.post(
        ADD,
        {
            "kind": "yesno",
            "title": "Words",
            "reward": "0.10",
            "assignments_per_hit": 1,
            "assignment_duration": "twenty minutes",
            "lifetime": "7 00:00:00",
            "auto_approval_delay": "3 00:00:00",
            "config": "{}",
            "spam_min_gold": 3,
            "spam_max_upper": "0.4",
            "gold_share": "0.1",
            "overlap_confidence": "0.95",
            "overlap_max_width": "1.0",
            "requirements-TOTAL_FORMS": 0,
            "requirements-INITIAL_FORMS": 0,
        },
    )
    page = response.content.decode()
    assert response.status_code == 200
    assert "Enter a duration as [days] hours:minutes:seconds" in page
    assert not Campaign.objects.filter(title="Words").exists()


def test_progress_comes_right_after_the_status(desk, requester):
    CampaignFactory(owner_user=requester)
    page = desk.get("/admin/hits/campaign/").content.decode()
    columns = re.findall(r'<th scope="col" class="[^"]*column-(\w+)', page)
    assert columns[:3] == ["title", "status", "progress"]
