"""Celery beat tasks of the HIT machinery (thin wrappers around idempotent services).

* ``hits.expire_assignments`` -- accepted assignments past their deadline -> expired
  (their slots go back to the pool);
* ``hits.auto_approve`` -- submitted assignments whose auto-approval delay has passed ->
  approved, with the reward in the ledger;
* ``hits.finish_campaigns`` -- campaigns past their lifetime -> finished;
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


@shared_task(name="hits.worker_gold_refresh", **TASK_OPTIONS)
def worker_gold_refresh(self) -> int:
    from hits.skills import worker_gold_refresh as refresh

    return refresh()
