"""The HIT demo content: valid campaigns of both kinds, gated by a test, loaded once."""

from __future__ import annotations

import pytest
from django.core.management import call_command

from crowdplatform.accounts.models import RobotClient
from hits.models import HIT, Campaign, QualificationType
from hits.selectors import campaigns_available_for, campaigns_locked_for

pytestmark = pytest.mark.django_db


def test_load_demo_creates_hit_campaigns_once(settings, tmp_path, django_user_model):
    settings.VAR_DIR = tmp_path
    call_command("load_demo")
    counts = (Campaign.objects.count(), HIT.objects.count(), QualificationType.objects.count())
    call_command("load_demo")
    assert (
        Campaign.objects.count(),
        HIT.objects.count(),
        QualificationType.objects.count(),
    ) == counts
    kinds = set(Campaign.objects.values_list("kind", flat=True))
    assert kinds == {"build", "rate", "outline", "group", "grade"}
    assert set(Campaign.objects.values_list("status", flat=True)) == {"published"}
    robot = RobotClient.objects.get(name="demo-robot")
    assert Campaign.objects.filter(owner_client=robot, kind="build").exists()
    worker = django_user_model.objects.get(username="worker")
    open_titles = {o.campaign.title for o in campaigns_available_for(worker=worker)}
    assert {"Build a model for the robot", "Rate ten houses"} <= open_titles
    locked = {c.title: tests for c, _, tests in campaigns_locked_for(worker=worker)}
    assert [t.name for t in locked["Name the parts yourself"]] == ["Grid basics"]


def test_load_demo_has_a_supervisor_with_an_item_to_adjudicate(settings, tmp_path, client):
    from hits.demo_kinds import SUPERVISOR_PASSWORD

    settings.VAR_DIR = tmp_path
    call_command("load_demo")
    assert client.login(username="supervisor", password=SUPERVISOR_PASSWORD)
    page = client.get("/hits/supervise/").content.decode()
    assert "Grade eight houses" in page and "spread" in page
    outline = Campaign.objects.get(title="Outline the objects on the table")
    assert outline.hits.count() == 3
    group = Campaign.objects.get(title="Sort the objects")
    assert len(group.hits.get().payload["crops"]) == 12
