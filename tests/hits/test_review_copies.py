"""The review screen flags identical free-form answers (build grids) from different
accounts, and never categorical ones, where honest workers agree exactly."""

from __future__ import annotations

import pytest
from django.test import Client

from hits.selectors import duplicate_answers
from tests.factories import UserFactory
from tests.hits import factories as yesno_factories
from tests.hits.factories_kinds import AssignmentFactory, CampaignFactory, HITFactory, cells_with

pytestmark = pytest.mark.django_db
CHANGELIST = "/admin/hits/assignment/"


def build_answer(cells) -> dict:
    return {"cells": cells, "title": "", "part_names": ["roof", "", "", ""]}


@pytest.fixture
def desk(requester) -> Client:
    client = Client()
    client.force_login(requester)
    return client


def rows_of(page: str) -> dict[str, str]:
    """Assignment id -> its changelist row (the HTML up to the next row's checkbox)."""
    marker = 'name="_selected_action" value="'
    out = {}
    for chunk in page.split(marker)[1:]:
        pk, rest = chunk.split('"', 1)
        out[pk] = rest
    return out


def test_identical_build_grids_from_two_accounts_are_flagged(desk, requester):
    campaign = CampaignFactory(owner_user=requester)
    copied = build_answer(cells_with(red=[3, 4, 5], blue=[12]))
    alice, bob, carol = (UserFactory(username=n, password=None) for n in ("alice", "bob", "carol"))
    a = AssignmentFactory(hit=HITFactory(campaign=campaign), worker=alice, answer=copied)
    b = AssignmentFactory(hit=HITFactory(campaign=campaign), worker=bob, answer=copied)
    c = AssignmentFactory(
        hit=HITFactory(campaign=campaign), worker=carol, answer=build_answer(cells_with(red=[0]))
    )
    rows = rows_of(desk.get(CHANGELIST).content.decode())
    assert "same answer as bob" in rows[str(a.pk)]
    assert "same answer as alice" in rows[str(b.pk)]
    assert "same answer as" not in rows[str(c.pk)]
    only = rows_of(desk.get(CHANGELIST + "?copies=yes").content.decode())
    assert set(only) == {str(a.pk), str(b.pk)}
    page = desk.get(f"{CHANGELIST}{a.pk}/change/").content.decode()
    assert "same answer as bob" in page


def test_one_worker_repeating_themself_and_gold_hits_are_not_copies(requester):
    campaign = CampaignFactory(owner_user=requester)
    same = build_answer(cells_with(green=[40]))
    worker = UserFactory(password=None)
    AssignmentFactory(hit=HITFactory(campaign=campaign), worker=worker, answer=same)
    AssignmentFactory(hit=HITFactory(campaign=campaign), worker=worker, answer=same)
    gold = HITFactory(campaign=campaign, is_gold=True, gold_answer=same)
    for _ in range(2):
        AssignmentFactory(hit=gold, worker=UserFactory(password=None), answer=same)
    assert duplicate_answers(campaign_ids=[campaign.pk]) == {}


def test_identical_categorical_answers_are_not_flagged(desk, requester):
    campaign = yesno_factories.CampaignFactory(owner_user=requester)
    hit = yesno_factories.HITFactory(campaign=campaign)
    for _ in range(2):
        yesno_factories.AssignmentFactory(
            hit=hit,
            worker=UserFactory(password=None),
            status="submitted",
            answer={"value": "yes", "comment": ""},
            submitted_at=hit.created_at,
        )
    assert duplicate_answers(campaign_ids=[campaign.pk]) == {}
    assert "same answer as" not in desk.get(CHANGELIST).content.decode()
