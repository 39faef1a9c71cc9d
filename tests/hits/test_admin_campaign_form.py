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


def _outline_form(**extra):
    return {
        "kind": "outline",
        "title": "Outline the kitchen",
        "reward": "0.10",
        "assignments_per_hit": 3,
        "assignment_duration": "00:20:00",
        "lifetime": "7 00:00:00",
        "auto_approval_delay": "3 00:00:00",
        "config": "",
        "spam_min_gold": 3,
        "spam_max_upper": "0.4",
        "gold_share": "0.1",
        "overlap_confidence": "0.95",
        "overlap_max_width": "1.0",
        "requirements-TOTAL_FORMS": 0,
        "requirements-INITIAL_FORMS": 0,
        **extra,
    }


def test_each_kind_setting_is_a_field_with_help_and_creates_the_campaign_without_json(desk):
    page = desk.get(ADD).content.decode()
    assert 'name="outline__all_done_rule"' in page and 'name="group__min_size"' in page
    assert "Clusters with fewer crops are dropped from the consensus." in page
    assert '<option value="majority">majority</option>' in page
    response = desk.post(
        ADD,
        _outline_form(
            outline__all_done_rule="majority", outline__all_done_k="5", outline__min_area="40"
        ),
    )
    assert response.status_code == 302, response.content.decode()[:3000]
    campaign = Campaign.objects.get(title="Outline the kitchen")
    assert campaign.config["all_done_rule"] == "majority"
    assert campaign.config["all_done_k"] == 5 and campaign.config["min_area"] == 40.0
    assert campaign.config["max_rounds"] == 10  # untouched settings keep their defaults
    edit = desk.get(f"/admin/hits/campaign/{campaign.pk}/change/").content.decode()
    assert 'name="outline__all_done_k" value="5"' in edit
    assert 'name="group__min_size"' not in edit  # only the campaign's own kind


def test_a_bad_setting_is_an_error_on_its_field(desk):
    response = desk.post(ADD, _outline_form(outline__all_done_k="99"))
    assert response.status_code == 200
    assert "Ensure this value is less than or equal to 25." in response.content.decode()
    assert not Campaign.objects.filter(title="Outline the kitchen").exists()
