"""Celery tasks of the tilegame app: thin wrappers taking IDs.

``webhook_deliver``              POSTs one webhook delivery; retried with exponential
                                 backoff on network errors and 5xx (see
                                 ``tilegame.webhooks``); idempotent (a delivered delivery is
                                 never sent again).
``matching_constant_estimate``   periodic (``TILEGAME_CM_ESTIMATE_SECONDS``, default 300 s):
                                 re-estimates ``c_m`` from live play.
"""

from __future__ import annotations

from celery import shared_task
from django.conf import settings

from crowdplatform.celery import app as celery_app

from .webhooks import WebhookTransientError, delivery_attempt

WEBHOOK_MAX_RETRIES = 8


@shared_task(
    bind=True,
    acks_late=True,
    autoretry_for=(WebhookTransientError,),
    retry_backoff=True,
    retry_backoff_max=3600,
    retry_jitter=True,
    max_retries=WEBHOOK_MAX_RETRIES,
    time_limit=90,
    soft_time_limit=60,
    ignore_result=True,
)
def webhook_deliver(self, delivery_id: int) -> None:
    if self.request.is_eager and self.app.conf.task_eager_propagates:
        # Eager mode without a broker (the embedded default): Celery would raise its Retry
        # to the caller instead of scheduling it, so try the attempts now, without waiting.
        for attempt in range(self.max_retries + 1):
            try:
                delivery_attempt(delivery_id=delivery_id, final=attempt >= self.max_retries)
                return
            except WebhookTransientError:
                continue
        return
    delivery_attempt(delivery_id=delivery_id, final=self.request.retries >= self.max_retries)


@shared_task(bind=True, acks_late=True, time_limit=300, soft_time_limit=240, ignore_result=True)
def matching_constant_estimate(self) -> None:
    from .services.rates import rate_estimate_update

    rate_estimate_update()


def _schedule(sender, **kwargs) -> None:
    sender.add_periodic_task(
        float(getattr(settings, "TILEGAME_CM_ESTIMATE_SECONDS", 300.0)),
        matching_constant_estimate.s(),
        name="tilegame: re-estimate the matching constant c_m",
    )


# on_after_finalize fires once; a module imported after that schedules at once (adding the
# same entry again overwrites it).
if celery_app.finalized:
    _schedule(celery_app)
else:
    celery_app.on_after_finalize.connect(_schedule)
