"""The novel-object scenario over the real HTTP API: the robot uploads its sharp frames and
posts outline, group and grade campaigns; simulated workers do the HITs through the worker
pages; the requester approves in the admin; the robot grasps with the winning models."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

from robots.sim.vision import renderer_unavailable_reason  # noqa: E402

pytestmark = [
    pytest.mark.slow,
    pytest.mark.django_db(transaction=True),
    pytest.mark.skipif(
        renderer_unavailable_reason() is not None, reason=str(renderer_unavailable_reason())
    ),
]


@pytest.fixture
def novel_server(live_server, settings, monkeypatch):
    """The live server with fast hashing, room for the workers' sign-ups, media served from
    this test's folder, a requester and their verified robot."""
    import crowdplatform.urls
    from crowdplatform.accounts.services import requester_create, robot_client_create

    settings.PASSWORD_HASHERS = ["django.contrib.auth.hashers.MD5PasswordHasher"]
    settings.SIGNUP_LIMIT_PER_HOUR = 100
    for pattern in crowdplatform.urls.urlpatterns:
        if "document_root" in getattr(pattern, "default_args", {}):
            monkeypatch.setitem(pattern.default_args, "document_root", settings.MEDIA_ROOT)
    requester = requester_create(username="novel-rita", password="novel-pass-123")
    _, token = robot_client_create(name="novel-robot", owner=requester, verified=True)
    return live_server.url, token, {"username": "novel-rita", "password": "novel-pass-123"}


def test_the_scenario_runs_through_the_platform_and_grasps(novel_server, tmp_path):
    from hits.models import Assignment, Campaign
    from robots.scenarios.base import ScenarioContext, registry
    from robots.scenarios.novel_objects import NovelConfig

    url, token, requester = novel_server
    scenario = registry()["novel-objects"]
    config = NovelConfig.small(seed=2)
    config.objects = 2
    config.runs = 1
    config.baseline = False
    ctx = ScenarioContext(
        base_url=url,
        robot_token=token,
        out_dir=tmp_path,
        seed=2,
        workers=3,
        quick=True,
        accounts={"requester": requester},
    )
    report = scenario.run(ctx, config)
    assert (tmp_path / "novel_objects.json").exists()
    campaigns = report["crowd"]["campaigns"]
    assert set(campaigns) == {"outline", "group", "grade"}
    # every HIT was answered and every answer approved by the requester in the admin
    for kind, campaign_id in campaigns.items():
        campaign = Campaign.objects.get(pk=campaign_id)
        assert campaign.kind == kind
        statuses = set(
            Assignment.objects.filter(hit__campaign=campaign).values_list("status", flat=True)
        )
        assert statuses == {"approved"}
    assert report["crowd"]["workers"] == 3
    assert report["crowd"]["unknown_pictures"] == 0  # workers recognised every picture
    assert report["crowd"]["refused_answers"] == 0
    assert report["group"]["clusters"] >= 1
    graded = [o for o in report["models"] if o.get("model")]
    assert graded and all(len(o["candidates"]) == 16 for o in graded)
    grade_hits = Campaign.objects.get(pk=campaigns["grade"]).hits.count()
    assert grade_hits == 12 * report["group"]["clusters"]  # 16 models x 3 showings / 4
    assert len(report["grasp_runs"]) == report["ours"]["runs"]
    for name in ("capture.png", "masks.png", "candidates.png"):
        assert (tmp_path / name).exists()
