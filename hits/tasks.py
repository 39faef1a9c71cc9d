"""Celery beat tasks of the HIT machinery (thin wrappers around idempotent services).

* ``hits.expire_assignments`` -- accepted assignments past their deadline -> expired
  (their slots go back to the pool);
* ``hits.auto_approve`` -- submitted assignments whose auto-approval delay has passed ->
  approved, with the reward in the ledger;
* ``hits.finish_campaigns`` -- campaigns past their lifetime -> finished;
* ``hits.pipeline_advance`` (enqueued after a review of a pipeline's campaign) and
  ``hits.pipelines_sweep`` (beat, ``PIPELINE_SWEEP_SECONDS``) -- a pipeline whose stage is
  complete posts its next stage or stores its clusters (:mod:`hits.services.pipelines`).
* ``hits.worker_gold_refresh`` -- each worker's gold counts into their one skill record
  (``LABELS_SKILL_REFRESH_SECONDS``).

Each is a status-checked UPDATE, so running one twice, or concurrently with a requester's
review, never approves, expires or pays anything twice. The period is
``settings.HITS_BEAT_SECONDS`` (default 60 s).
"""

from __future__ import annotations

from celery import shared_task
from django.db import DatabaseError, OperationalError

from .services import assignments_auto_approve, assignments_expire_overdue, campaigns_finish_expired
from .services.pipelines import pipeline_advance, pipelines_running_ids

TRANSIENT = (OperationalError, DatabaseError)
TASK_OPTIONS = {
    "bind": True,
    "acks_late": True,
    "autoretry_for": TRANSIENT,
    "retry_backoff": True,
    "max_retries": 3,
    "time_limit": 120,
    "soft_time_limit": 100,
    "ignore_result": True,
}


@shared_task(name="hits.expire_assignments", **TASK_OPTIONS)
def expire_assignments(self) -> int:
    return assignments_expire_overdue()


@shared_task(name="hits.auto_approve", **TASK_OPTIONS)
def auto_approve(self) -> int:
    return assignments_auto_approve()


@shared_task(name="hits.finish_campaigns", **TASK_OPTIONS)
def finish_campaigns(self) -> int:
    return campaigns_finish_expired()


@shared_task(name="hits.pipeline_advance", **TASK_OPTIONS)
def advance_pipeline(self, pipeline_id: int) -> str:
    return pipeline_advance(pipeline_id=pipeline_id)


@shared_task(name="hits.pipelines_sweep", **TASK_OPTIONS)
def pipelines_sweep(self) -> int:
    """Advance every running pipeline (the safety net for a lost or failed task)."""
    moved = 0
    for pk in pipelines_running_ids():
        moved += pipeline_advance(pipeline_id=pk) in ("grouping", "done")
    return moved


@shared_task(name="hits.worker_gold_refresh", **TASK_OPTIONS)
def worker_gold_refresh(self) -> int:
    from hits.skills import worker_gold_refresh as refresh

    return refresh()
