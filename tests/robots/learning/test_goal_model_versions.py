"""Training goal model versions: the service, the Celery task, serving and caching."""

from __future__ import annotations

from datetime import timedelta

import pytest
from django.utils import timezone

from robots.imitation.goal_model import GoalModel
from robots.learning import selectors, services
from robots.learning.models import GoalModelVersion
from robots.learning.tasks import goal_model_train_task
from tests.robots.factories import FakeDemonstration, synthetic_demos

pytestmark = pytest.mark.django_db


@pytest.fixture
def demos(monkeypatch):
    """The approved demonstrations the platform sees; tests replace the list's content."""
    current = synthetic_demos(12)
    calls = []
    specified = []

    def fake(*, campaign_ids=None, specified="full"):
        calls.append(campaign_ids)
        fake.specified.append(specified)
        return list(current)

    monkeypatch.setattr(selectors, "approved_demonstrations", fake)
    fake.current = current
    fake.calls = calls
    fake.specified = specified
    return fake


def _one_class_only(demos):
    tree = [d for d in demos.current if d.class_name == "tree"][:5]
    demos.current[:] = tree


def test_training_stores_a_ready_version_with_parameters_and_held_out_metrics(demos):
    version = services.goal_model_train()
    assert version.status == "ready"
    assert version.version == 1
    assert version.training_size == len(demos.current) == 108
    assert version.trained_at is not None
    held = version.metrics["held_out"]
    assert held["train"] + held["test"] == 108
    assert held["test"] == round(0.2 * 108)
    # synthetic demonstrations of nine distinct templates are easy to tell apart
    assert held["class"] > 0.7
    assert set(held["parts"]) == {"red", "yellow", "green", "blue"}
    assert 0.0 <= held["all_four"] <= min(held["parts"].values())
    assert sum(version.metrics["class_counts"].values()) == 108
    stored = GoalModelVersion.objects.get(pk=version.pk)
    model = GoalModel.from_dict(stored.parameters)
    assert model.n_samples_fit_ == 108
    assert set(model.classes_) == {d.class_name for d in demos.current}


def test_too_few_demonstrations_are_refused_with_a_clear_error(demos):
    _one_class_only(demos)
    with pytest.raises(services.TrainingDataError, match="at least 2 classes") as info:
        services.goal_model_train()
    assert "5 demonstration(s) of 1 class(es): tree (5)" in str(info.value)
    failed = GoalModelVersion.objects.get()
    assert failed.status == "failed"
    assert "at least 2 classes" in failed.error
    assert failed.parameters is None
    assert selectors.serving_goal_model() is None


def test_a_failed_training_leaves_the_previous_model_serving(demos):
    first = services.goal_model_train()
    _one_class_only(demos)
    with pytest.raises(services.TrainingDataError):
        services.goal_model_train()
    version, model = selectors.serving_goal_model()
    assert version.pk == first.pk
    assert model.n_samples_fit_ == 108
    assert list(GoalModelVersion.objects.values_list("version", "status")) == [
        (2, "failed"),
        (1, "ready"),
    ]


def test_the_previous_model_serves_while_a_new_one_trains(
    demos, django_capture_on_commit_callbacks
):
    first = services.goal_model_train()
    demos.current[:] = demos.current[:60]
    with django_capture_on_commit_callbacks(execute=False) as callbacks:
        pending = services.goal_model_training_request()
    assert pending.status == "training" and pending.version == 2
    assert selectors.serving_version().pk == first.pk  # not trained yet: v1 serves
    assert len(callbacks) == 1
    callbacks[0]()  # the task runs (eagerly) now
    version, model = selectors.serving_goal_model()
    assert version.pk == pending.pk
    assert model.n_samples_fit_ == 60


def test_a_crash_inside_fitting_marks_the_version_failed_and_keeps_serving(demos, monkeypatch):
    first = services.goal_model_train()

    def boom(data, **kwargs):
        raise RuntimeError("numerical trouble")

    monkeypatch.setattr(services, "fit_and_evaluate", boom)
    with pytest.raises(RuntimeError):
        services.goal_model_train()
    failed = GoalModelVersion.objects.get(version=2)
    assert failed.status == "failed"
    assert "RuntimeError: numerical trouble" in failed.error
    assert selectors.serving_version().pk == first.pk


def test_task_trains_the_requested_version_once_even_if_redelivered(
    demos, django_capture_on_commit_callbacks
):
    with django_capture_on_commit_callbacks(execute=True):
        version = services.goal_model_training_request(campaign_ids=[7, 3, 7])
    version.refresh_from_db()
    assert version.status == "ready"
    assert version.campaign_ids == [3, 7]
    assert demos.calls == [[3, 7]]
    trained_at = version.trained_at
    goal_model_train_task.delay(version_id=version.pk)  # a redelivered message
    version.refresh_from_db()
    assert version.trained_at == trained_at
    assert demos.calls == [[3, 7]]  # nothing was read or fitted again


def test_task_without_a_version_requests_one_over_the_given_campaigns(
    demos, django_capture_on_commit_callbacks
):
    with django_capture_on_commit_callbacks(execute=True):
        goal_model_train_task.delay(campaign_ids=[5])
    version = GoalModelVersion.objects.get()
    assert (version.status, version.campaign_ids) == ("ready", [5])


def test_identical_requests_while_one_is_training_share_a_version(
    demos, django_capture_on_commit_callbacks
):
    with django_capture_on_commit_callbacks(execute=False) as callbacks:
        a = services.goal_model_training_request()
        b = services.goal_model_training_request()
        c = services.goal_model_training_request(campaign_ids=[1])
    assert a.pk == b.pk != c.pk
    assert len(callbacks) == 2
    assert GoalModelVersion.objects.count() == 2


def test_a_version_stuck_in_training_is_abandoned_by_the_next_request(demos, settings):
    settings.IMITATION_TRAIN_TIME_LIMIT = 60
    stuck = GoalModelVersion.objects.create(version=1)
    GoalModelVersion.objects.filter(pk=stuck.pk).update(
        created_at=timezone.now() - timedelta(minutes=5)
    )
    fresh = services.goal_model_training_request()
    stuck.refresh_from_db()
    assert stuck.status == "failed" and "abandoned" in stuck.error
    assert fresh.pk != stuck.pk and fresh.version == 2


def test_the_newest_ready_version_serves_and_is_deserialised_once(demos, monkeypatch):
    services.goal_model_train()
    demos.current[:] = demos.current[:50]
    services.goal_model_train()
    loads = []
    original = GoalModel.from_dict.__func__

    def counting(cls, data):
        loads.append(data["n_samples_fit"])
        return original(cls, data)

    monkeypatch.setattr(GoalModel, "from_dict", classmethod(counting))
    for _ in range(5):
        version, model = selectors.serving_goal_model()
    assert version.version == 2
    assert model.n_samples_fit_ == 50
    assert loads == [50]


def test_training_reads_real_approved_build_answers_when_hits_datasets_exists(
    django_capture_on_commit_callbacks,
):
    datasets = pytest.importorskip("hits.datasets", reason="hits.datasets not written yet")
    from tests.robots.factories import build_answer, build_campaign

    campaign = build_campaign()
    other = build_campaign(title="Other")
    demos = synthetic_demos(6, random_state=3)
    for d in demos:
        build_answer(campaign, grid=d.grid, class_name=d.class_name, part_names=d.part_names)
    # neither rejected nor still-submitted answers are demonstrations
    build_answer(
        campaign,
        grid=demos[0].grid,
        class_name="car",
        part_names=demos[0].part_names,
        status="rejected",
    )
    build_answer(
        campaign,
        grid=demos[1].grid,
        class_name="car",
        part_names=demos[1].part_names,
        status="submitted",
    )
    build_answer(other, grid=demos[2].grid, class_name="fish", part_names=demos[2].part_names)
    assert len(datasets.demonstrations(campaign_ids=[campaign.pk])) == len(demos)

    with django_capture_on_commit_callbacks(execute=True):
        version = services.goal_model_training_request(campaign_ids=[campaign.pk])
    version.refresh_from_db()
    assert version.status == "ready", version.error
    assert version.training_size == len(demos)
    assert version.metrics["class_counts"] == {
        name: sum(d.class_name == name for d in demos) for name in {d.class_name for d in demos}
    }
    everything = services.goal_model_train()
    assert everything.training_size == len(demos) + 1


def test_fake_demonstrations_follow_the_hits_contract():
    """Guards the fake used above against drift from hits.datasets.Demonstration."""
    datasets = pytest.importorskip("hits.datasets", reason="hits.datasets not written yet")
    real = {f.name for f in datasets.Demonstration.__dataclass_fields__.values()}
    fake = set(FakeDemonstration.__dataclass_fields__)
    assert fake <= real  # the real one may carry more (e.g. the worker's title)


def test_a_training_that_hits_the_soft_time_limit_is_marked_failed(demos, monkeypatch):
    from celery.exceptions import SoftTimeLimitExceeded

    def slow(data, **kwargs):
        raise SoftTimeLimitExceeded()

    monkeypatch.setattr(services, "fit_and_evaluate", slow)
    version = GoalModelVersion.objects.create(version=1)
    goal_model_train_task.delay(version_id=version.pk)
    version.refresh_from_db()
    assert version.status == "failed" and version.error.startswith("timed out after")
    assert goal_model_train_task.acks_late is True
    assert goal_model_train_task.soft_time_limit < goal_model_train_task.time_limit


def test_the_robot_that_asked_is_told_when_training_is_done(
    demos, robot, django_capture_on_commit_callbacks
):
    """goal_model.trained goes to the requesting robot's webhook_url (and to nobody else)."""
    from rest_framework.test import APIClient

    from crowdplatform.webhooks.models import WebhookDelivery

    client, token = robot
    client.webhook_url = "http://127.0.0.1:9/events"
    client.save(update_fields=["webhook_url"])
    api = APIClient()
    api.credentials(HTTP_AUTHORIZATION=f"Token {token}")
    with django_capture_on_commit_callbacks(execute=True):
        assert api.post("/api/v1/imitation/train/", {}, format="json").status_code == 202
    delivery = WebhookDelivery.objects.get(event="goal_model.trained")
    assert delivery.client_id == client.pk and delivery.url == client.webhook_url
    version = GoalModelVersion.objects.get()
    assert delivery.subject == f"goal_model:{version.version}"
    assert '"status":"ready"' in delivery.body


def test_no_webhook_url_no_training_event(demos, robot):
    services.goal_model_train(requested_by=None)
    from crowdplatform.webhooks.models import WebhookDelivery

    assert not WebhookDelivery.objects.exists()


def test_training_uses_fully_specified_answers_unless_partial_ones_are_asked_for():
    """Seed 000 §IV-B: the goal model learns from system-specified (fully specified) data;
    partially specified answers are used only when a training asks for them."""
    from tests.robots.factories import build_answer, build_campaign

    full = build_campaign(title="Full")
    partial = build_campaign(title="Partial")
    partial.config = {**partial.config, "specified": "partial"}
    partial.save(update_fields=["config"])
    demos = synthetic_demos(4, random_state=5)
    for d in demos:
        build_answer(full, grid=d.grid, class_name=d.class_name, part_names=d.part_names)
    for d in demos[:7]:
        build_answer(partial, grid=d.grid, class_name=d.class_name, part_names=d.part_names)

    default = services.goal_model_train()
    assert (default.specified, default.training_size) == ("full", len(demos))
    assert default.metrics["specified"] == "full"
    only_partial = services.goal_model_train(specified="partial")
    assert only_partial.training_size == 7
    both = services.goal_model_train(specified="any")
    assert both.training_size == len(demos) + 7
