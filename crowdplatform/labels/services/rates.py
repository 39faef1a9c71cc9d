"""Live calibration of the matching constant ``c_m`` (seed 001 §3, eq. 1).

:func:`rate_estimate_update` is run by the Celery beat task
``tilegame.tasks.matching_constant_estimate``: it collects the recent observation
windows (:func:`tilegame.selectors.observation_windows`), estimates ``c_m`` with
:func:`tilegame.matching_rate.estimate_cm` (Poisson maximum likelihood) and stores a
:class:`~tilegame.models.RateEstimate`. With too little data
(``LABELS_CM_MIN_MATCHES`` matches, default 20) nothing is stored, and the newest
estimate -- or, before the first, the paper's 0.0241 s⁻¹ -- stays in use.
"""

from __future__ import annotations

from datetime import datetime

from django.conf import settings
from django.core.cache import cache

from crowdplatform.labels.matching_rate import estimate_cm
from crowdplatform.labels.models import RateEstimate
from crowdplatform.labels.selectors import CM_CACHE_KEY, observation_windows


def rate_estimate_update(*, now: datetime | None = None) -> RateEstimate | None:
    """Re-estimate ``c_m`` from live data; the new row, or None when data is too thin."""
    minimum = int(settings.LABELS_CM_MIN_MATCHES)
    estimate = estimate_cm(observation_windows(now=now), min_matches=minimum)
    if estimate is None:
        return None
    row = RateEstimate.objects.create(
        c_m=estimate.c_m,
        se=estimate.se,
        sd=estimate.sd,
        windows=estimate.windows,
        matches=estimate.matches,
        exposure=estimate.exposure,
    )
    cache.delete(CM_CACHE_KEY)
    return row
