"""Celery beat tasks of the HIT machinery (thin wrappers around idempotent services).

* ``hits.expire_assignments`` -- accepted assignments past their deadline -> expired
  (their slots go back to the pool);
* ``hits.auto_approve`` -- submitted assignments whose auto-approval delay has passed ->
  approved, with the reward in the ledger;
* ``hits.finish_campaigns`` -- campaigns past their lifetime -> finished.

Each is a status-checked UPDATE, so running one twice, or concurrently with a requester's
review, never approves, expires or pays anything twice. The period is
``settings.HITS_BEAT_SECONDS`` (default 60 s).
"""

from __future__ import annotations

from celery import shared_task
from django.conf import settings
from django.db import DatabaseError, OperationalError

from crowdplatform.celery import app as celery_app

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


def _schedule(sender, **kwargs) -> None:
    period = float(getattr(settings, "HITS_BEAT_SECONDS", 60.0))
    sender.add_periodic_task(
        period, expire_assignments.s(), name="hits: expire overdue assignments"
    )
    sender.add_periodic_task(period, auto_approve.s(), name="hits: auto-approve submitted work")
    sender.add_periodic_task(period, finish_campaigns.s(), name="hits: finish expired campaigns")


# The signal fires once, when the app is finalised; if this module is imported after that
# (autodiscovery late in a process), schedule at once. Adding an entry again overwrites it.
if celery_app.finalized:
    _schedule(celery_app)
else:
    celery_app.on_after_finalize.connect(_schedule)
