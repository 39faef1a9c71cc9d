"""Celery tasks of robot jobs: thin wrappers taking ids.

* ``jobs.requeue_expired`` -- periodic (``ROBOT_JOB_SWEEP_SECONDS``): jobs whose lease ran
  out go back to pending (or fail after ``ROBOT_JOB_MAX_ATTEMPTS`` claims);
* ``jobs.create`` -- how other apps dispatch a job when its trigger happens (a label
  accepted, a campaign finished, a candidate chosen), by name and after their commit::

      celery_app.signature("jobs.create").delay(
          client_id=robot.pk, kind="sort_bottle", key=f"label:{label.pk}",
          payload={...}, source=f"label:{label.pk}")

  The key makes it idempotent: a retried or repeated trigger makes one job.
* ``jobs.dispatch_fired`` -- periodic (``ROBOT_JOB_SWEEP_SECONDS``): the jobs of triggers
  whose ``jobs.create`` enqueue was lost (see ``crowdplatform.core.jobspec``).

Both are status-checked or keyed writes, so running one twice changes nothing.
"""

from __future__ import annotations

from typing import Any

from celery import shared_task
from django.db import DatabaseError, OperationalError

from crowdplatform.accounts.models import RobotClient
from robots.jobs.services import job_create, jobs_dispatch_fired, jobs_requeue_expired

TRANSIENT = (OperationalError, DatabaseError)


@shared_task(
    name="jobs.requeue_expired",
    bind=True,
    acks_late=True,
    autoretry_for=TRANSIENT,
    retry_backoff=True,
    max_retries=3,
    time_limit=120,
    soft_time_limit=100,
    ignore_result=True,
)
def requeue_expired(self) -> dict[str, int]:
    return jobs_requeue_expired()


@shared_task(
    name="jobs.create",
    bind=True,
    acks_late=True,
    reject_on_worker_lost=True,
    autoretry_for=TRANSIENT,
    retry_backoff=True,
    max_retries=5,
    time_limit=60,
    soft_time_limit=50,
    ignore_result=True,
)
def create(
    self,
    *,
    client_id: int,
    kind: str,
    key: str,
    payload: dict[str, Any] | None = None,
    source: str = "",
) -> int | None:
    """Create the job once per ``(client, key)``; returns its id (None: no such client)."""
    client = RobotClient.objects.filter(pk=client_id, is_active=True).first()
    if client is None:
        return None
    job, _ = job_create(client=client, kind=kind, key=key, payload=payload, source=source)
    return job.pk


@shared_task(
    name="jobs.dispatch_fired",
    bind=True,
    acks_late=True,
    autoretry_for=TRANSIENT,
    retry_backoff=True,
    max_retries=3,
    time_limit=120,
    soft_time_limit=100,
    ignore_result=True,
)
def dispatch_fired(self) -> int:
    return jobs_dispatch_fired()
