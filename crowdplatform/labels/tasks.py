"""Celery tasks of the label system: thin wrappers taking IDs.

``matching_constant_estimate``   periodic (``LABELS_CM_ESTIMATE_SECONDS``, default 300 s,
                                 scheduled in ``crowdplatform.celery``): re-estimates
                                 ``c_m`` from live play.
"""

from __future__ import annotations

from celery import shared_task


@shared_task(
    name="labels.matching_constant_estimate",
    bind=True,
    acks_late=True,
    time_limit=300,
    soft_time_limit=240,
    ignore_result=True,
)
def matching_constant_estimate(self) -> None:
    from crowdplatform.labels.services.rates import rate_estimate_update

    rate_estimate_update()
