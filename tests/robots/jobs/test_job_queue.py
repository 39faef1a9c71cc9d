"""The robot-job queue: one job per trigger, claims under a lease, idempotent reports,
lapsed leases back to pending."""

from __future__ import annotations

import json
import threading
from datetime import timedelta

import pytest
from django.db import connection, transaction
from django.utils import timezone

from crowdplatform.celery import beat_schedule
from crowdplatform.webhooks.models import WebhookDelivery
from robots.jobs import tasks
from robots.jobs.models import RobotJob
from robots.jobs.services import (
    RobotJobConflict,
    job_cancel,
    job_claim,
    job_create,
    job_finish,
    job_progress,
    jobs_requeue_expired,
)
from tests.factories import RobotClientFactory
from tests.robots.jobs.factories import job

pytestmark = pytest.mark.django_db
S = RobotJob.Status


@pytest.fixture
def arm(db):
    return RobotClientFactory(name="arm", webhook_url="https://robot.example.org/hooks")


@pytest.fixture
def sorter(db):
    return RobotClientFactory(name="sorter")


def _status(pk: int) -> str:
    return RobotJob.objects.values_list("status", flat=True).get(pk=pk)


# --- creation ------------------------------------------------------------------------------


def test_a_trigger_firing_twice_makes_one_job_and_one_webhook(arm):
    payload = {"grid": [1] * 81, "class_name": "house"}
    first, created = job_create(client=arm, kind="build_model", key="candidate:7", payload=payload)
    again, created_again = job_create(
        client=arm, kind="build_model", key="candidate:7", payload=payload
    )
    assert (created, created_again) == (True, False)
    assert again.pk == first.pk and RobotJob.objects.count() == 1
    assert WebhookDelivery.objects.filter(event="robot_job.created").count() == 1


def test_a_key_is_unique_per_robot_and_a_reused_key_with_other_work_is_refused(arm, sorter):
    job_create(client=arm, kind="build_model", key="label:3", payload={"a": 1})
    with pytest.raises(RobotJobConflict) as excinfo:
        job_create(client=arm, kind="build_model", key="label:3", payload={"a": 2})
    assert excinfo.value.code == "key_conflict"
    other, created = job_create(client=sorter, kind="sort_bottle", key="label:3")
    assert created and other.client == sorter
    assert RobotJob.objects.count() == 2


def test_creation_writes_the_created_webhook_to_the_robots_url_in_its_transaction(
    arm, sorter, django_capture_on_commit_callbacks
):
    with django_capture_on_commit_callbacks() as callbacks:
        made, _ = job_create(
            client=arm, kind="grasp_object", key="k", payload={"model": 4}, source="candidate:4"
        )
    delivery = WebhookDelivery.objects.get(event="robot_job.created")
    assert (delivery.client, delivery.url, delivery.subject) == (
        arm,
        "https://robot.example.org/hooks",
        f"robot_job:{made.pk}",
    )
    body = json.loads(delivery.body)
    assert body["robot_job"]["id"] == made.pk
    assert body["robot_job"]["payload"] == {"model": 4}
    assert body["robot_job"]["source"] == "candidate:4"
    assert len(callbacks) == 1  # the delivery is enqueued after commit

    job(sorter)  # no webhook_url: the robot polls, nothing is sent
    assert WebhookDelivery.objects.count() == 1

    with pytest.raises(RuntimeError), transaction.atomic():
        job(arm, key="rolled-back")
        raise RuntimeError
    assert not RobotJob.objects.filter(key="rolled-back").exists()
    assert WebhookDelivery.objects.count() == 1


def test_the_create_task_is_idempotent_by_key(arm):
    first = tasks.create.delay(client_id=arm.pk, kind="sort_bottle", key="label:9").get()
    again = tasks.create.delay(client_id=arm.pk, kind="sort_bottle", key="label:9").get()
    assert first == again and RobotJob.objects.count() == 1
    assert tasks.create.delay(client_id=999999, kind="generic", key="x").get() is None


# --- claims and leases ---------------------------------------------------------------------


def test_a_claim_takes_the_oldest_pending_jobs_of_the_calling_robot_only(arm, sorter):
    theirs = job(sorter, kind="sort_bottle")
    first, second, third = job(arm), job(arm), job(arm)
    claimed = job_claim(client=arm, claim_id="c1", limit=2)
    assert [j.pk for j in claimed] == [first.pk, second.pk]
    assert all(j.status == S.CLAIMED and j.attempts == 1 for j in claimed)
    assert (_status(third.pk), _status(theirs.pk)) == (S.PENDING, S.PENDING)
    assert [j.pk for j in job_claim(client=arm, claim_id="c2", limit=5)] == [third.pk]
    assert job_claim(client=arm, claim_id="c3") == []


def test_a_claim_can_ask_for_kinds(arm):
    job(arm, kind="build_model")
    grasp = job(arm, kind="grasp_object")
    assert [j.pk for j in job_claim(client=arm, claim_id="g", kinds=["grasp_object"])] == [grasp.pk]


def test_a_repeated_claim_returns_the_same_jobs_and_claims_nothing_more(arm):
    first, second = job(arm), job(arm)
    taken = job_claim(client=arm, claim_id="retry-me")
    again = job_claim(client=arm, claim_id="retry-me", limit=5)
    assert [j.pk for j in again] == [j.pk for j in taken] == [first.pk]
    assert again[0].attempts == 1 and again[0].lease_until == taken[0].lease_until
    assert _status(second.pk) == S.PENDING
    job_finish(client=arm, job_id=first.pk, status="done", outcome={})
    assert [j.status for j in job_claim(client=arm, claim_id="retry-me")] == [S.DONE]


def test_the_lease_is_the_setting_by_default_or_what_the_claim_asks_within_bounds(arm, settings):
    from crowdplatform.core.errors import InvalidInput

    job(arm), job(arm)
    now = timezone.now()
    settings.ROBOT_JOB_LEASE_SECONDS = 120
    (default,) = job_claim(client=arm, claim_id="a", now=now)
    assert default.lease_until == now + timedelta(seconds=120)
    (asked,) = job_claim(client=arm, claim_id="b", lease_seconds=900, now=now)
    assert asked.lease_until == now + timedelta(seconds=900)
    with pytest.raises(InvalidInput) as excinfo:
        job_claim(client=arm, claim_id="c", lease_seconds=settings.ROBOT_JOB_MAX_LEASE_SECONDS + 1)
    assert excinfo.value.field == "lease_seconds"


def test_progress_makes_the_job_running_and_renews_its_lease(arm):
    made = job(arm)
    start = timezone.now()
    job_claim(client=arm, claim_id="p", lease_seconds=60, now=start)
    later = start + timedelta(seconds=50)
    reported = job_progress(
        client=arm, job_id=made.pk, progress={"placed": 3, "of": 12}, claim_id="p", now=later
    )
    assert reported.status == S.RUNNING and reported.progress == {"placed": 3, "of": 12}
    assert reported.lease_until == later + timedelta(seconds=60)
    assert reported.started_at == later
    # a progress report keeps the job out of the requeue past its first lease
    assert jobs_requeue_expired(now=start + timedelta(seconds=90)) == {"pending": 0, "failed": 0}


def test_a_lapsed_lease_goes_back_to_pending_by_the_beat_task_and_is_claimed_again(arm):
    made = job(arm)
    long_ago = timezone.now() - timedelta(hours=1)
    job_claim(client=arm, claim_id="crashed", lease_seconds=60, now=long_ago)
    job_progress(client=arm, job_id=made.pk, progress={"placed": 5}, now=long_ago)
    assert tasks.requeue_expired.delay().get() == {"pending": 1, "failed": 0}
    assert tasks.requeue_expired.delay().get() == {"pending": 0, "failed": 0}
    made.refresh_from_db()
    assert (made.status, made.claim_id, made.lease_until, made.progress) == (
        S.PENDING,
        "",
        None,
        {},
    )
    # the crashed claim no longer holds it; a new claim takes it as a second attempt
    with pytest.raises(RobotJobConflict) as excinfo:
        job_finish(client=arm, job_id=made.pk, status="done", claim_id="crashed")
    assert excinfo.value.code == "not_claimed"
    (again,) = job_claim(client=arm, claim_id="fresh")
    assert again.pk == made.pk and again.attempts == 2
    with pytest.raises(RobotJobConflict) as excinfo:
        job_progress(client=arm, job_id=made.pk, progress={}, claim_id="crashed")
    assert excinfo.value.code == "lease_lost"


def test_a_job_whose_lease_lapses_on_every_attempt_fails(arm, settings):
    settings.ROBOT_JOB_MAX_ATTEMPTS = 2
    made = job(arm)
    long_ago = timezone.now() - timedelta(hours=1)
    for n in range(2):
        job_claim(client=arm, claim_id=f"try-{n}", lease_seconds=10, now=long_ago)
        jobs_requeue_expired()
    made.refresh_from_db()
    assert made.status == S.FAILED and made.attempts == 2
    assert made.outcome["error"] == "lease_expired" and made.finished_at is not None
    assert job_claim(client=arm, claim_id="try-3") == []


def test_a_claim_first_returns_the_robots_own_lapsed_jobs(arm):
    made = job(arm)
    job_claim(client=arm, claim_id="old", lease_seconds=10, now=timezone.now() - timedelta(hours=1))
    (taken,) = job_claim(client=arm, claim_id="new")  # no beat run in between
    assert taken.pk == made.pk and taken.claim_id == "new"


# --- outcomes ----------------------------------------------------------------------------------


def test_the_same_outcome_twice_changes_nothing_and_another_outcome_is_a_conflict(arm):
    made = job(arm)
    job_claim(client=arm, claim_id="o")
    outcome = {"placed": 12, "displaced_mm": [0.4, 1.2], "success": True}
    done, changed = job_finish(
        client=arm, job_id=made.pk, status="done", outcome=outcome, claim_id="o"
    )
    assert changed and done.status == S.DONE and done.outcome == outcome
    finished_at = done.finished_at
    again, changed_again = job_finish(
        client=arm, job_id=made.pk, status="done", outcome=dict(outcome), claim_id="o"
    )
    assert not changed_again and again.finished_at == finished_at
    for status, other in (("done", {**outcome, "placed": 11}), ("failed", outcome)):
        with pytest.raises(RobotJobConflict) as excinfo:
            job_finish(client=arm, job_id=made.pk, status=status, outcome=other)
        assert excinfo.value.code == "outcome_conflict"
    made.refresh_from_db()
    assert made.outcome == outcome and made.status == S.DONE
    with pytest.raises(RobotJobConflict) as excinfo:
        job_progress(client=arm, job_id=made.pk, progress={"late": True})
    assert excinfo.value.code == "finished"


def test_an_outcome_needs_a_claim_and_another_robots_job_is_not_found(arm, sorter):
    from crowdplatform.core.errors import NotFound

    made = job(arm)
    with pytest.raises(RobotJobConflict) as excinfo:
        job_finish(client=arm, job_id=made.pk, status="done")
    assert excinfo.value.code == "not_claimed"
    job_claim(client=arm, claim_id="mine")
    with pytest.raises(NotFound):
        job_finish(client=sorter, job_id=made.pk, status="failed", outcome={})
    assert _status(made.pk) == S.CLAIMED


def test_a_cancelled_job_tells_the_robot_to_stop(arm):
    made = job(arm)
    job_claim(client=arm, claim_id="x")
    assert job_cancel(job=made) is True
    assert job_cancel(job=made) is False
    for report in (
        lambda: job_progress(client=arm, job_id=made.pk, progress={"n": 1}, claim_id="x"),
        lambda: job_finish(client=arm, job_id=made.pk, status="done", claim_id="x"),
    ):
        with pytest.raises(RobotJobConflict) as excinfo:
            report()
        assert excinfo.value.code == "cancelled"
    assert _status(made.pk) == S.CANCELLED


def test_the_beat_schedule_runs_the_requeue_at_the_configured_period(settings):
    settings.ROBOT_JOB_SWEEP_SECONDS = 42.0
    entries = [e for e in beat_schedule().values() if e["task"] == "jobs.requeue_expired"]
    assert entries == [{"task": "jobs.requeue_expired", "schedule": 42.0}]


# --- concurrency (PostgreSQL) --------------------------------------------------------------


@pytest.mark.django_db(transaction=True)
def test_concurrent_claimers_never_get_the_same_job():
    if connection.vendor != "postgresql":
        pytest.skip("real concurrency needs PostgreSQL (SQLite serialises writers)")
    arm = RobotClientFactory(name="busy-arm")
    made = {job(arm).pk for _ in range(30)}
    claimers = 8
    barrier = threading.Barrier(claimers)
    taken: dict[int, list[int]] = {}
    errors: list[BaseException] = []

    def claim_until_empty(n: int) -> None:
        from django.db import connection as thread_connection

        mine: list[int] = []
        try:
            barrier.wait()
            for round_ in range(40):
                got = job_claim(client=arm, claim_id=f"w{n}-{round_}", limit=2)
                if not got:
                    break
                mine += [j.pk for j in got]
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)
        finally:
            taken[n] = mine
            thread_connection.close()

    threads = [threading.Thread(target=claim_until_empty, args=(n,)) for n in range(claimers)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    every = [pk for pks in taken.values() for pk in pks]
    assert len(every) == len(set(every)), "a job was claimed twice"
    assert set(every) == made
    assert set(RobotJob.objects.values_list("attempts", flat=True)) == {1}
