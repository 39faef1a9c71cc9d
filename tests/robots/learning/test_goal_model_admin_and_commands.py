"""The requester's view of goal models (admin), the train_goal_model command, the demo."""

from __future__ import annotations

import pytest
from django.core.management import CommandError, call_command
from django.test import Client
from rest_framework.test import APIClient

from crowdplatform.accounts.services import requester_group_ensure
from robots.learning import selectors, services
from robots.learning.models import GoalModelVersion
from tests.factories import PASSWORD, UserFactory
from tests.robots.factories import grid_from_rows, synthetic_demos

pytestmark = pytest.mark.django_db

CHANGELIST = "/admin/learning/goalmodelversion/"


@pytest.fixture
def demos(monkeypatch):
    current = synthetic_demos(12)
    monkeypatch.setattr(selectors, "approved_demonstrations", lambda **kw: list(current))
    return current


@pytest.fixture
def requester_browser() -> Client:
    user = UserFactory(username="rita", is_staff=True)
    user.groups.add(requester_group_ensure())
    browser = Client()
    assert browser.login(username="rita", password=PASSWORD)
    return browser


def test_admin_lists_versions_with_their_metrics_and_the_serving_one(requester_browser, demos):
    ready = services.goal_model_train()
    demos[:] = demos[:3]
    demos[:] = [d for d in demos if d.class_name == demos[0].class_name]
    with pytest.raises(services.TrainingDataError):
        services.goal_model_train()
    page = requester_browser.get(CHANGELIST)
    assert page.status_code == 200
    html = page.content.decode()
    class_acc = f"{100 * ready.metrics['held_out']['class']:.1f} %"
    assert class_acc in html
    assert "failed" in html and "ready" in html
    assert html.count('alt="True"') == 1  # exactly one version serves
    assert "Train a new version" in html
    detail = requester_browser.get(f"{CHANGELIST}{ready.pk}/change/")
    assert detail.status_code == 200
    held = ready.metrics["held_out"]
    assert "Held-out accuracy" in detail.content.decode()
    assert f"train {held['train']} / test {held['test']}" in detail.content.decode()


def test_admin_button_and_action_train_new_versions(
    requester_browser, demos, django_capture_on_commit_callbacks
):
    with django_capture_on_commit_callbacks(execute=True):
        response = requester_browser.post(f"{CHANGELIST}train/", follow=True)
    assert response.status_code == 200
    first = GoalModelVersion.objects.get()
    assert first.status == "ready" and first.requested_by.username == "rita"
    assert "Goal model v1 is training" in response.content.decode()
    with django_capture_on_commit_callbacks(execute=True):
        requester_browser.post(
            CHANGELIST, {"action": "retrain", "_selected_action": [first.pk]}, follow=True
        )
    assert list(GoalModelVersion.objects.values_list("version", "status")) == [
        (2, "ready"),
        (1, "ready"),
    ]
    assert requester_browser.get(f"{CHANGELIST}train/").status_code == 405


def test_staff_without_requester_rights_cannot_train_from_the_admin(demos):
    user = UserFactory(username="viewer", is_staff=True)
    from django.contrib.auth.models import Permission

    user.user_permissions.add(Permission.objects.get(codename="view_goalmodelversion"))
    browser = Client()
    browser.login(username="viewer", password=PASSWORD)
    assert browser.get(CHANGELIST).status_code == 200
    assert "Train a new version" not in browser.get(CHANGELIST).content.decode()
    browser.post(f"{CHANGELIST}train/")
    assert GoalModelVersion.objects.count() == 0


def test_command_trains_and_prints_held_out_accuracy(demos, capsys):
    call_command("train_goal_model")
    out = capsys.readouterr().out
    version = GoalModelVersion.objects.get()
    assert f"Goal model v{version.version} ready: 108 approved demonstrations" in out
    assert f"{100 * version.metrics['held_out']['class']:5.1f}%" in out


def test_command_refuses_too_few_demonstrations(demos):
    demos[:] = demos[:1]
    with pytest.raises(CommandError, match="at least 2 classes"):
        call_command("train_goal_model")
    with pytest.raises(CommandError, match="not build campaigns: 12345"):
        call_command("train_goal_model", "--campaign", "12345")


def test_command_synthetic_version_is_named_synthetic(capsys):
    call_command("train_goal_model", "--synthetic", "--n-per-class", "8", "--seed", "4")
    version = GoalModelVersion.objects.get()
    assert version.source == "synthetic"
    assert version.synthetic == {"n_per_class": 8, "random_state": 4}
    assert version.training_size == 9 * 8
    assert "72 synthetic demonstrations" in capsys.readouterr().out


def test_demo_trains_a_synthetic_model_once_so_the_endpoints_work(settings, tmp_path):
    settings.VAR_DIR = tmp_path
    call_command("load_demo")
    call_command("load_demo")
    version = GoalModelVersion.objects.get()
    assert (version.status, version.source) == ("ready", "synthetic")
    token = (tmp_path / "demo_robot_token.txt").read_text().strip()
    api = APIClient()
    api.credentials(HTTP_AUTHORIZATION=f"Token {token}")
    tree = grid_from_rows(
        ["..GGG..", ".GRGRG.", ".GGGGG.", "..GRG..", "...Y...", "...Y...", "..YYY.."], 1, 1
    )
    inferred = api.post("/api/v1/imitation/infer/", {"grid": list(tree)}, format="json").json()
    assert inferred["mpe"]["class"] == "tree"
    body = api.post("/api/v1/imitation/candidates/", {"grid": list(tree)}, format="json").json()
    assert body["class_name"] == "tree"
    assert [c["score"] for c in body["candidates"]] == ["d", "sd", "vd"]
    assert all(c["key"].startswith("synthetic:") for c in body["candidates"])


def test_demo_prefers_approved_answers_when_they_cover_two_classes(demos, settings, tmp_path):
    settings.VAR_DIR = tmp_path
    call_command("load_demo")
    version = GoalModelVersion.objects.get()
    assert (version.source, version.training_size) == ("approved", len(demos))
