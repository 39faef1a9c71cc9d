"""The campaign page's "Review submitted work" link and the "By campaign" filter open the
review list (Django 5.2 refused the old ``hit__campaign__id__exact`` parameter with a 400)."""

from __future__ import annotations

import re

import pytest
from django.test import Client

from hits.models import Assignment
from tests.hits.factories import AssignmentFactory, CampaignFactory, HITFactory, requester_user

pytestmark = pytest.mark.django_db


def test_review_submitted_work_opens_from_the_campaign_page():
    rita = requester_user("rita")
    mine, other = CampaignFactory(owner_user=rita), CampaignFactory()
    for campaign in (mine, other):
        AssignmentFactory(
            hit=HITFactory(campaign=campaign),
            status=Assignment.Status.SUBMITTED,
            answer={"value": "yes"},
            submitted_at=campaign.created_at,
        )
    browser = Client()
    browser.force_login(rita)
    page = browser.get(f"/admin/hits/campaign/{mine.pk}/change/").content.decode()
    link = (
        re.search(r'href="(/admin/hits/assignment/\?[^"]+)"', page).group(1).replace("&amp;", "&")
    )
    listing = browser.get(link)
    assert listing.status_code == 200
    body = listing.content.decode()
    assert "1 assignment" in body and mine.title in body and other.title not in body


def test_the_campaigns_hit_list_link_opens_too():
    rita = requester_user("rita")
    mine = CampaignFactory(owner_user=rita)
    HITFactory(campaign=mine)
    browser = Client()
    browser.force_login(rita)
    page = browser.get(f"/admin/hits/campaign/{mine.pk}/change/").content.decode()
    link = re.search(r'href="(/admin/hits/hit/\?[^"]+)"', page).group(1).replace("&amp;", "&")
    assert browser.get(link).status_code == 200
