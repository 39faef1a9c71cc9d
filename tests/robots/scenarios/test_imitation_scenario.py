"""The imitation scenario end to end on a small run, over the real HTTP API of a live
server (seed 000 §V-A): the user's model, the crowd's builds and ratings, training, three
candidates, the simulated user's pick, the robot's job built by the MuJoCo arm, the
outcome stored and visible to the user, the render served back."""

from __future__ import annotations

import json

import pytest

from robots.jobs.models import RobotJob
from robots.learning.models import DifficultyModel, GoalModelVersion, ImitationRequest
from robots.scenarios.base import ScenarioContext, registry

pytestmark = pytest.mark.django_db(transaction=True)


@pytest.fixture
def server(live_server, settings, monkeypatch):
    import crowdplatform.urls
    from crowdplatform.accounts.services import robot_client_create
    from tests.factories import PASSWORD, UserFactory

    settings.PASSWORD_HASHERS = ["django.contrib.auth.hashers.MD5PasswordHasher"]
    settings.SIGNUP_LIMIT_PER_HOUR = 1000
    for pattern in crowdplatform.urls.urlpatterns:
        if "document_root" in getattr(pattern, "default_args", {}):
            monkeypatch.setitem(pattern.default_args, "document_root", settings.MEDIA_ROOT)
    owner = UserFactory(username="uma-scenario")
    robot, token = robot_client_create(name="gambit-sim", owner=owner, verified=True)
    return (
        live_server.url,
        token,
        robot,
        {"user": {"username": owner.username, "password": PASSWORD}},
    )


def test_the_imitation_scenario_runs_all_seven_steps_over_http(server, tmp_path):
    url, token, robot, accounts = server
    module = registry()["imitation"]
    messages = []
    ctx = ScenarioContext(
        base_url=url,
        robot_token=token,
        out_dir=tmp_path / "imitation",
        seed=1,
        workers=4,
        quick=True,
        accounts=accounts,
        progress=lambda text, fraction=None: messages.append(text),
    )
    report = module.run(ctx)
    json.dumps(report)  # JSON-ready

    assert report["status"] == "done"
    assert [s["state"] for s in report["steps"]] == ["done"] * 7
    assert [c["score"] for c in report["candidates"]] == ["d", "sd", "vd"]
    assert report["chosen"] == "vd"
    assert report["inferred"]["trained_on"]["specified"] == "full"
    assert report["render_served_matches_upload"] is True
    for name in ("built.png", "candidates.png", "imitation.png"):
        assert (tmp_path / "imitation" / name).read_bytes()[:4] == b"\x89PNG"

    # what the platform stored: the request, the goal model, the robot's jobs and outcome
    request = ImitationRequest.objects.get(pk=report["request"])
    assert request.client == robot and request.status == "done" and request.chosen == "vd"
    version = GoalModelVersion.objects.get(pk=request.goal_model_id)
    assert version.status == "ready" and version.specified == "full"
    job = RobotJob.objects.get(pk=request.job_id)
    assert job.status == "done" and job.payload["score"] == "vd"
    assert job.payload["grid"] == next(
        c["grid"] for c in request.candidates["candidates"] if c["score"] == "vd"
    )
    assert job.outcome["n_blocks"] == sum(1 for c in job.payload["grid"] if c)
    assert report["outcome"]["success"] == job.outcome["success"]
    practice = RobotJob.objects.filter(key__startswith=f"imitation:{request.pk}:practice:")
    assert practice.count() == 10 and not practice.exclude(status="done").exists()
    # the learned difficulty was fitted on the robot's build outcomes (unless they all agreed)
    if DifficultyModel.objects.filter(client=robot).exists():
        assert report["learned_difficulty"]["n_builds"] >= 10
        assert {"log_loss", "auc"} <= set(report["learned_difficulty"]["hand_set"])
    assert any("chose vd" in m for m in messages)
