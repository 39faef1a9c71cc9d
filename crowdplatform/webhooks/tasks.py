"""Celery tasks of the webhooks app: thin wrappers taking IDs.

``webhook_deliver``   POSTs one delivery; retried with exponential backoff on network
                      errors, 5xx, 408/425/429 (see ``crowdplatform.webhooks.services``);
                      idempotent (a delivered delivery is never sent again).
``webhooks_sweep``    periodic: enqueues pending deliveries whose enqueue or worker was
                      lost (``WEBHOOK_SWEEP_SECONDS``).
"""

from __future__ import annotations

from celery import shared_task
from django.conf import settings
from django.db import DatabaseError
from kombu.exceptions import OperationalError as BrokerError

from crowdplatform.webhooks.services import (
    WebhookTransientError,
    deliveries_sweep,
    delivery_attempt,
)


@shared_task(
    name="webhooks.deliver",
    bind=True,
    acks_late=True,
    reject_on_worker_lost=True,
    autoretry_for=(WebhookTransientError, DatabaseError, BrokerError),
    retry_backoff=True,
    retry_backoff_max=600,  # CELERY_TASK_MAX_COUNTDOWN: below the visibility timeout
    retry_jitter=True,
    max_retries=30,  # the bound of WEBHOOK_MAX_RETRIES; the task stops at the setting itself
    time_limit=90,
    soft_time_limit=60,
    ignore_result=True,
)
def webhook_deliver(self, delivery_id: int) -> None:
    max_retries = int(settings.WEBHOOK_MAX_RETRIES)
    if self.request.is_eager and self.app.conf.task_eager_propagates:
        # Eager mode without a broker (the embedded default): Celery would raise its Retry
        # to the caller instead of scheduling it, so try the attempts now, without waiting.
        for attempt in range(max_retries + 1):
            try:
                delivery_attempt(delivery_id=delivery_id, final=attempt >= max_retries)
                return
            except WebhookTransientError:
                continue
        return
    delivery_attempt(
        delivery_id=delivery_id,
        final=self.request.retries >= max_retries,
        token=str(self.request.id or ""),
    )


@shared_task(
    name="webhooks.sweep",
    bind=True,
    acks_late=True,
    time_limit=120,
    soft_time_limit=100,
    ignore_result=True,
)
def webhooks_sweep(self) -> None:
    deliveries_sweep()
