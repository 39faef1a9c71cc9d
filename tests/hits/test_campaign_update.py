"""Changing a campaign, in the service and in the admin: the terms workers took the HITs on
(reward, assignments per HIT, the three durations) are fixed once it has been published;
a new config must fit every HIT, however many there are; the admin writes through the
services and shows each refusal on its field."""

from __future__ import annotations

from datetime import timedelta
from decimal import Decimal
from unittest import mock

import pytest
from django.test import Client

from crowdplatform.core.errors import Conflict, InvalidInput
from hits.kinds import KindValidationError
from hits.models import HIT, Campaign
from hits.services import (
    LOCKED_AFTER_PUBLISHING,
    CampaignFieldLocked,
    CampaignStateError,
    ConfigDoesNotFitHits,
    campaign_update,
)
from tests.hits.factories import CampaignFactory, HITFactory

pytestmark = pytest.mark.django_db

#: A different value for each locked field than CampaignFactory's.
NEW_TERMS = {
    "reward": Decimal("0.50"),
    "assignments_per_hit": 5,
    "assignment_duration": timedelta(minutes=45),
    "lifetime": timedelta(days=30),
    "auto_approval_delay": timedelta(days=1),
}


def stored(campaign: Campaign) -> dict:
    return Campaign.objects.values(*NEW_TERMS, "title", "config").get(pk=campaign.pk)


def test_a_draft_changes_freely():
    campaign = CampaignFactory(status="draft", published_at=None, expires_at=None)
    campaign_update(campaign=campaign, title="Renamed", config={"strict": True}, **NEW_TERMS)
    assert stored(campaign) == {**NEW_TERMS, "title": "Renamed", "config": {"strict": True}}


@pytest.mark.parametrize("status", ["published", "paused", "finished"])
@pytest.mark.parametrize("field", LOCKED_AFTER_PUBLISHING)
def test_the_terms_of_a_published_campaign_are_fixed(status, field):
    campaign = CampaignFactory(status=status)
    before = stored(campaign)
    with pytest.raises(CampaignFieldLocked) as exc:
        campaign_update(campaign=campaign, title="Renamed", **{field: NEW_TERMS[field]})
    assert isinstance(exc.value, Conflict) and isinstance(exc.value, CampaignStateError)
    assert exc.value.fields == [field] and exc.value.field == field
    assert field.replace("_", " ") in exc.value.detail
    assert stored(campaign) == before  # the title did not change either


def test_a_paused_draft_that_was_published_once_stays_fixed():
    campaign = CampaignFactory(status="paused")
    Campaign.objects.filter(pk=campaign.pk).update(status="draft")  # published_at stays
    with pytest.raises(CampaignFieldLocked):
        campaign_update(campaign=campaign, reward=Decimal("0.01"))


def test_the_same_terms_again_and_other_fields_are_fine_after_publishing():
    campaign = CampaignFactory()
    same = {name: getattr(campaign, name) for name in LOCKED_AFTER_PUBLISHING}
    same["reward"] = "0.10"  # as typed: the same amount
    updated = campaign_update(
        campaign=campaign, title="Renamed", description="New words", spam_min_gold=5, **same
    )
    assert (updated.title, updated.description, updated.spam_min_gold) == (
        "Renamed",
        "New words",
        5,
    )
    assert stored(campaign)["reward"] == Decimal("0.10")


def test_every_locked_field_is_named_at_once():
    campaign = CampaignFactory()
    with pytest.raises(CampaignFieldLocked) as exc:
        campaign_update(campaign=campaign, **NEW_TERMS)
    assert exc.value.fields == list(LOCKED_AFTER_PUBLISHING)


def test_bad_values_are_refused_naming_the_field():
    campaign = CampaignFactory(status="draft", published_at=None)
    with pytest.raises(InvalidInput) as exc:
        campaign_update(campaign=campaign, assignments_per_hit=0)
    assert exc.value.field == "assignments_per_hit"
    with pytest.raises(KindValidationError) as bad_config:
        campaign_update(campaign=campaign, config={"colour": "red"})
    assert "config.colour" in bad_config.value.errors
    with pytest.raises(TypeError):
        campaign_update(campaign=campaign, status="finished")  # status has its own services


def test_the_kind_cannot_change_once_there_are_hits():
    campaign = CampaignFactory(status="draft", published_at=None)
    HITFactory(campaign=campaign)
    with pytest.raises(CampaignStateError) as exc:
        campaign_update(campaign=campaign, kind="build", config={})
    assert exc.value.field == "kind"
    assert Campaign.objects.get(pk=campaign.pk).kind == "yesno"


def test_a_new_config_is_checked_against_every_hit_not_only_the_first_ten_thousand():
    """Build HITs fit ``specified: full`` with part names, ``partial`` without. The one HIT
    that does not fit the new config comes after 10 000 that do."""
    campaign = CampaignFactory(kind="build", config={"specified": "partial"})
    fits = {"class_name": "house", "part_names": ["roof", "", "", ""]}
    HIT.objects.bulk_create(HIT(campaign=campaign, payload=fits) for _ in range(10_000))
    misfit = HIT.objects.create(campaign=campaign, payload={"class_name": "tree"})
    with pytest.raises(ConfigDoesNotFitHits) as exc:
        campaign_update(campaign=campaign, config={"specified": "full"})
    assert [(pk, field) for pk, field, _ in exc.value.misfits] == [(misfit.pk, "part_names")]
    assert exc.value.lines()[0].startswith(f"HIT {misfit.pk} does not fit this config")
    assert f"hits[{misfit.pk}].part_names" in exc.value.errors
    assert Campaign.objects.get(pk=campaign.pk).config["specified"] == "partial"


def test_many_misfits_are_counted_and_the_first_named():
    campaign = CampaignFactory(kind="build", config={"specified": "full"})
    HIT.objects.bulk_create(
        HIT(campaign=campaign, payload={"class_name": "house", "part_names": ["roof", "", "", ""]})
        for _ in range(25)
    )
    with pytest.raises(ConfigDoesNotFitHits) as exc:
        campaign_update(campaign=campaign, config={"specified": "partial"})
    assert len(exc.value.misfits) == 20 and exc.value.more == 5
    assert exc.value.lines()[-1] == "... and 5 more HITs do not fit it."


def test_a_gold_answer_must_fit_the_new_config_too():
    from tests.hits.factories_kinds import cells_with

    campaign = CampaignFactory(kind="build", config={"specified": "partial"})
    payload = {"class_name": "house"}
    answer = {
        "cells": cells_with(red=[0, 1]),
        "title": "A house",
        "part_names": ["roof", "", "", ""],
    }
    gold = HIT.objects.create(campaign=campaign, payload=payload, is_gold=True, gold_answer=answer)
    # a new instruction variant is fine for the payload and for this gold answer ...
    campaign_update(campaign=campaign, config={"specified": "partial", "data_source": "local"})
    # ... and a gold answer the kind no longer takes is named
    HIT.objects.filter(pk=gold.pk).update(gold_answer={"cells": [0] * 81})
    with pytest.raises(ConfigDoesNotFitHits) as exc:
        campaign_update(campaign=campaign, config={"specified": "partial", "data_source": "crowd"})
    assert exc.value.misfits[0][0] == gold.pk
    assert exc.value.misfits[0][1].startswith("gold_answer")


# --------------------------------------------------------------------------- the admin


def change_form(campaign: Campaign, **overrides) -> dict:
    data = {
        "kind": campaign.kind,
        "title": campaign.title,
        "description": campaign.description,
        "instructions": campaign.instructions,
        "reward": str(campaign.reward),
        "assignments_per_hit": campaign.assignments_per_hit,
        "assignment_duration": "00:10:00",
        "lifetime": "7 00:00:00",
        "auto_approval_delay": "3 00:00:00",
        "config": '{"strict": false}',
        "spam_min_gold": 3,
        "spam_max_upper": "0.4",
        "gold_share": "0.1",
        "overlap_confidence": "0.95",
        "overlap_max_width": "1.0",
        "requirements-TOTAL_FORMS": 0,
        "requirements-INITIAL_FORMS": 0,
    }
    data.update(overrides)
    return data


@pytest.fixture
def desk(requester) -> Client:
    client = Client()
    client.force_login(requester)
    return client


def test_the_admin_refuses_new_terms_on_the_field(desk, requester):
    campaign = CampaignFactory(owner_user=requester)
    url = f"/admin/hits/campaign/{campaign.pk}/change/"
    response = desk.post(url, change_form(campaign, reward="0.99", lifetime="30 00:00:00"))
    assert response.status_code == 200
    errors = response.context["adminform"].form.errors
    assert set(errors) == {"reward", "lifetime"}
    assert "reward cannot change after the campaign was published" in errors["reward"][0]
    assert stored(campaign)["reward"] == Decimal("0.10")
    assert "Fixed since the campaign was published" in response.content.decode()


def test_the_admin_saves_other_changes_through_the_service(desk, requester):
    campaign = CampaignFactory(owner_user=requester)
    url = f"/admin/hits/campaign/{campaign.pk}/change/"
    with mock.patch("hits.admin.campaign_update", wraps=campaign_update) as service:
        response = desk.post(url, change_form(campaign, title="Renamed", config='{"strict": true}'))
    assert response.status_code == 302
    service.assert_called_once()
    assert stored(campaign)["title"] == "Renamed" and stored(campaign)["config"] == {"strict": True}


def test_the_admin_creates_through_the_service(desk, requester):
    from hits.services import campaign_create

    draft = CampaignFactory.build(title="Made in the admin", kind="yesno")
    with mock.patch("hits.admin.campaign_create", wraps=campaign_create) as service:
        response = desk.post(
            "/admin/hits/campaign/add/", change_form(draft, republish_rejected="on")
        )
    assert response.status_code == 302, response.content.decode()[:1000]
    service.assert_called_once()
    campaign = Campaign.objects.get(title="Made in the admin")
    assert (campaign.owner_user, campaign.status, campaign.republish_rejected) == (
        requester,
        "draft",
        True,
    )


def test_a_refusal_only_the_service_sees_rolls_the_save_back(desk, requester):
    """Published while the form was open: the service refuses, nothing is saved."""
    campaign = CampaignFactory(owner_user=requester, status="draft", published_at=None)
    url = f"/admin/hits/campaign/{campaign.pk}/change/"
    form = change_form(
        campaign,
        title="Renamed",
        reward="0.99",
        **{
            "requirements-TOTAL_FORMS": 1,
            "requirements-0-system": "approval_rate",
            "requirements-0-comparator": ">=",
            "requirements-0-value": "90",
        },
    )
    real_clean = __import__("hits.forms", fromlist=["x"]).campaign_changes_clean

    def publish_meanwhile(**kwargs):
        result = real_clean(**kwargs)
        Campaign.objects.filter(pk=campaign.pk).update(status="published")
        return result

    with mock.patch("hits.forms.campaign_changes_clean", side_effect=publish_meanwhile):
        response = desk.post(url, form, follow=True)
    messages = [str(m) for m in response.context["messages"]]
    assert any(m.startswith("Not saved: reward cannot change") for m in messages), messages
    assert stored(campaign)["title"] != "Renamed" and stored(campaign)["reward"] == Decimal("0.10")
    assert not campaign.requirements.exists()


def test_the_admin_names_the_hit_a_new_config_does_not_fit(desk, requester):
    campaign = CampaignFactory(owner_user=requester, kind="build", config={"specified": "full"})
    payload = {"class_name": "house", "part_names": ["roof", "", "", ""]}
    hit = HIT.objects.create(campaign=campaign, payload=payload)
    form = change_form(campaign, config='{"specified": "partial"}')
    response = desk.post(f"/admin/hits/campaign/{campaign.pk}/change/", form)
    errors = response.context["adminform"].form.errors
    assert list(errors) == ["config"]
    assert errors["config"][0].startswith(f"HIT {hit.pk} does not fit this config: part_names")
