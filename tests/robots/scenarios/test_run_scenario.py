"""``run_scenario``: clear errors, and a quick bottles run through the HTTP API in which
the sorter asks only about bottles below 90 % and sorts each correctly once its label's
robot job arrives."""

from __future__ import annotations

import json

import pytest
from django.core.management import CommandError, call_command

from robots.scenarios.base import ScenarioContext, registry


def test_the_registry_has_the_bottles_and_glove_scenarios():
    scenarios = registry()
    assert {"bottles", "glove"} <= set(scenarios)
    for module in scenarios.values():
        assert module.DESCRIPTION


def test_an_unknown_scenario_is_a_clear_error_naming_the_choices():
    with pytest.raises(CommandError) as caught:
        call_command("run_scenario", "juggling")
    message = str(caught.value)
    assert "Unknown scenario 'juggling'" in message and "bottles" in message and "glove" in message


@pytest.mark.django_db
def test_an_unreachable_base_url_is_a_clear_error():
    with pytest.raises(CommandError, match="Cannot reach the platform at http://127.0.0.1:9"):
        call_command("run_scenario", "bottles", "--base-url", "http://127.0.0.1:9")


@pytest.fixture
def platform(live_server, settings, monkeypatch):
    """The live server with fast password hashing, media served from this test's folder,
    the scenario's group and a verified robot's token."""
    import crowdplatform.urls
    from robots.learning.management.commands.run_scenario import (
        platform_group_ensure,
        scenario_robot,
    )
    from robots.scenarios import bottles

    settings.PASSWORD_HASHERS = ["django.contrib.auth.hashers.MD5PasswordHasher"]
    settings.TILEGAME_ACTION_BURST = 5000
    for pattern in crowdplatform.urls.urlpatterns:
        if "document_root" in getattr(pattern, "default_args", {}):
            monkeypatch.setitem(pattern.default_args, "document_root", settings.MEDIA_ROOT)
    for name, spec in bottles.platform_groups().items():
        platform_group_ensure(name, spec)
    client, token = scenario_robot("bottles")
    return live_server.url, client, token


@pytest.mark.django_db(transaction=True)
def test_a_quick_bottles_run_asks_below_090_and_sorts_by_the_jobs(platform, tmp_path):
    from robots.jobs.models import RobotJob
    from robots.scenarios import bottles

    url, client, token = platform
    ctx = ScenarioContext(
        base_url=url,
        robot_token=token,
        out_dir=tmp_path,
        seed=0,
        players=3,
        quick=True,
        accounts={"game": {"burst": 5000, "actions_per_second": 3.0}},
    )
    report = bottles.run(ctx)
    json.dumps(report)  # JSON-ready
    rows = report["bottles"]
    unsure = [r for r in rows if r["confidence"] < 0.9]
    assert unsure and len(unsure) < len(rows)  # both kinds in this scene
    assert report["asked_only_below_threshold"]
    assert all(r["source"] == "detector" for r in rows if r["confidence"] >= 0.9)
    assert all(r["source"] == "crowd" and r["correct"] for r in unsure), unsure
    assert report["with_people"]["accuracy"] == 1.0
    jobs = RobotJob.objects.filter(client=client, kind="sort_bottle")
    assert report["jobs"]["jobs_claimed"] == jobs.count() == len(unsure)
    assert set(jobs.values_list("status", flat=True)) == {"done"}
    assert {j.payload["bottle"] for j in jobs} == {r["name"] for r in unsure}
    for job in jobs:
        assert job.outcome["landed_in"] == job.payload["label"]["attribute"]
    assert (tmp_path / "bottles.png").stat().st_size > 10_000
    assert all((tmp_path / frame).exists() for frame in report["frames"])
