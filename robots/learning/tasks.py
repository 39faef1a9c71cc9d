"""Celery tasks of robots.learning: training goal models in the background, moving
imitation requests on (``learning.imitation_advance``, also a beat entry) and the
platform's simulated arm building a robot job (``learning.imitation_build``).

Time limits come from ``IMITATION_TRAIN_TIME_LIMIT`` when the task is enqueued
(``services.goal_model_training_request``), not at import.
"""

from __future__ import annotations

from celery import shared_task
from celery.exceptions import SoftTimeLimitExceeded
from django.db import InterfaceError, OperationalError

from robots.learning import imitation_requests, services


@shared_task(
    name="learning.train_goal_model",
    bind=True,
    acks_late=True,
    autoretry_for=(OperationalError, InterfaceError),
    retry_backoff=True,
    max_retries=3,
    ignore_result=True,
)
def goal_model_train_task(
    self, version_id: int | None = None, campaign_ids: list[int] | None = None
) -> None:
    """Train goal model version ``version_id`` (created by goal_model_training_request).

    Without ``version_id`` (e.g. from a periodic schedule) it requests a new version over
    ``campaign_ids`` (None: all build campaigns), which enqueues this task for it; while
    an identical request is still training, nothing new is queued. Redelivery is
    harmless: a version no longer in status ``training`` is left alone.
    """
    if version_id is None:
        services.goal_model_training_request(campaign_ids=campaign_ids)
        return
    try:
        services.goal_model_version_train(version_id=version_id)
    except SoftTimeLimitExceeded:
        services.goal_model_version_fail(
            version_id=version_id,
            error=f"timed out after {max(1, services.train_time_limit() - 30)} s",
        )


@shared_task(
    name="learning.imitation_advance",
    bind=True,
    acks_late=True,
    autoretry_for=(OperationalError, InterfaceError),
    retry_backoff=True,
    max_retries=3,
    time_limit=300,
    soft_time_limit=240,
    ignore_result=True,
)
def imitation_advance(self, request_id: int | None = None) -> None:
    """Move imitation request ``request_id`` on (None: every open one; the beat entry).
    Idempotent: each step is a status-checked move under the request's row lock."""
    if request_id is None:
        imitation_requests.imitation_requests_advance_open()
    else:
        imitation_requests.imitation_request_advance(request_id=request_id)


@shared_task(
    name="learning.imitation_build",
    bind=True,
    acks_late=True,
    autoretry_for=(OperationalError, InterfaceError),
    retry_backoff=True,
    max_retries=3,
    time_limit=300,
    soft_time_limit=240,
    ignore_result=True,
)
def imitation_build(self, job_id: int) -> None:
    """The platform's simulated arm builds robot job ``job_id`` (claims it, builds it in
    MuJoCo, renders it, reports the outcome). A job no longer pending is left alone."""
    imitation_requests.platform_arm_build(job_id=job_id)
