"""Reads with rules for the robots app: the serving goal model and the candidate pool.

The serving model is the newest ``ready`` :class:`GoalModelVersion`. Deserialising its
parameters costs a few milliseconds per thousand demonstrations, so each process keeps the
last few :class:`GoalModel` objects it built, keyed by the version's id *and* its
``trained_at`` (ids are reused after a rollback on SQLite; the pair is not).

The candidate pool stored with a version (:func:`stored_candidate_pool`) is cached the same
way. Its satisfaction vector (:func:`pool_satisfaction`) is cached per version and
:func:`ratings_token`, one aggregate over the approved rate answers that changes whenever
one is approved (or stops being approved): a request re-reads the ratings only then.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

import numpy as np
from django.db.models import Count, Max, Q, Sum

from hits import datasets
from hits.models import Assignment, Campaign
from robots.imitation.goal_model import GoalModel
from robots.imitation.pool import CandidatePool
from robots.imitation.synthetic import make_demonstrations
from robots.learning.models import LARGE_FIELDS, GoalModelVersion
from robots.learning.training import TrainingSet, training_set_from_demonstrations

T = TypeVar("T")

#: Distinct goal models / candidate pools kept per process.
CACHE_SIZE = 4
#: Neutral satisfaction (normalised to [0, 1]) for a demonstration nobody has rated.
NEUTRAL_SATISFACTION = 0.5


class _LruCache:
    """A tiny thread-safe LRU used for deserialised models and synthetic pools."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._items: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.Lock()

    def get_or_build(self, key: Hashable, build: Callable[[], T]) -> T:
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return self._items[key]
        value = build()  # outside the lock: building may take a while
        with self._lock:
            self._items[key] = value
            self._items.move_to_end(key)
            while len(self._items) > self.size:
                self._items.popitem(last=False)
        return value

    def clear(self) -> None:
        with self._lock:
            self._items.clear()


_models = _LruCache(CACHE_SIZE)
_pools = _LruCache(CACHE_SIZE)
_stored_pools = _LruCache(CACHE_SIZE)
_satisfaction = _LruCache(CACHE_SIZE)


def clear_caches() -> None:
    """Forget every cached goal model, candidate pool and satisfaction vector."""
    _models.clear()
    _pools.clear()
    _stored_pools.clear()
    _satisfaction.clear()


def _cache_key(version: GoalModelVersion) -> tuple[int, str]:
    return (version.pk, version.trained_at.isoformat() if version.trained_at else "")


# ---------------------------------------------------------------- model versions
def goal_model_versions():
    """Every version, newest first, without the large columns (parameters, pool)."""
    return GoalModelVersion.objects.defer(*LARGE_FIELDS).order_by("-version")


def serving_version() -> GoalModelVersion | None:
    """The newest ``ready`` version (large columns not loaded), or None before any training."""
    return (
        GoalModelVersion.objects.filter(status=GoalModelVersion.Status.READY)
        .defer(*LARGE_FIELDS)
        .order_by("-version")
        .first()
    )


def serving_version_id() -> int | None:
    version = serving_version()
    return version.pk if version else None


def goal_model_load(version: GoalModelVersion) -> GoalModel:
    """The fitted GoalModel of a ready version, deserialised once per process."""

    def build() -> GoalModel:
        params = (
            GoalModelVersion.objects.filter(pk=version.pk)
            .values_list("parameters", flat=True)
            .first()
        )
        if params is None:
            raise ValueError(f"goal model v{version.version} has no stored parameters")
        return GoalModel.from_dict(params)

    return _models.get_or_build(_cache_key(version), build)


def serving_goal_model() -> tuple[GoalModelVersion, GoalModel] | None:
    """``(version, model)`` of the serving version, or None while nothing is trained."""
    version = serving_version()
    if version is None:
        return None
    return version, goal_model_load(version)


# ------------------------------------------------------------------ the data
def approved_demonstrations(*, campaign_ids: list[int] | None = None) -> list[Any]:
    """Approved build answers as ``hits.datasets.Demonstration`` objects."""
    return list(datasets.demonstrations(campaign_ids=campaign_ids))


def unknown_build_campaigns(campaign_ids: list[int]) -> list[int]:
    """The ids among ``campaign_ids`` that are not build campaigns."""
    known = set(
        Campaign.objects.filter(pk__in=campaign_ids, kind="build").values_list("pk", flat=True)
    )
    return sorted(set(campaign_ids) - known)


def satisfaction_scores() -> dict[str, Any]:
    """Crowd satisfaction of rated demonstrations (over every rate campaign), by key."""
    return dict(datasets.satisfaction_scores(campaign_ids=None))


def synthetic_training_set(*, n_per_class: int, random_state: int) -> TrainingSet:
    """Synthetic demonstrations (robots.imitation.synthetic), keyed ``synthetic:<row>``."""
    grids, classes, parts = make_demonstrations(n_per_class, random_state=random_state)
    keys = tuple(f"synthetic:{i}" for i in range(grids.shape[0]))
    return TrainingSet(keys=keys, grids=grids.astype(np.uint8), classes=classes, parts=parts)


def training_set_of(version: GoalModelVersion) -> TrainingSet:
    """The demonstrations a version trains on (and its candidates come from)."""
    if version.source == GoalModelVersion.Source.SYNTHETIC:
        args = version.synthetic or {}
        return synthetic_training_set(
            n_per_class=int(args["n_per_class"]), random_state=int(args["random_state"])
        )
    return training_set_from_demonstrations(
        approved_demonstrations(campaign_ids=version.campaign_ids)
    )


def candidate_pool(version: GoalModelVersion) -> TrainingSet:
    """Demonstrations the candidates of a version without a stored pool are searched in.

    Only for versions trained before pools were stored (see :func:`stored_candidate_pool`).
    Approved versions read the approved build answers of their campaigns afresh (newly
    approved answers become candidates at once); synthetic versions regenerate their
    deterministic training set, cached per process.
    """
    if version.source == GoalModelVersion.Source.SYNTHETIC:
        return _pools.get_or_build(_cache_key(version), lambda: training_set_of(version))
    return training_set_of(version)


def satisfaction_of(keys: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Normalised satisfaction in [0, 1] (higher = better liked) and rating counts per key.

    A demonstration nobody rated gets :data:`NEUTRAL_SATISFACTION` and count 0.
    """
    scores = satisfaction_scores() if keys else {}
    values = np.full(len(keys), NEUTRAL_SATISFACTION, dtype=np.float64)
    counts = np.zeros(len(keys), dtype=np.int64)
    for i, key in enumerate(keys):
        sat = scores.get(key)
        if sat is not None and getattr(sat, "count", 0) > 0:
            values[i] = float(sat.normalised)
            counts[i] = int(sat.count)
    return values, counts


# ------------------------------------------------------- the stored candidate pool
def stored_candidate_pool(version: GoalModelVersion) -> CandidatePool | None:
    """The candidate pool stored with a version, loaded once per process.

    None for a version trained before pools were stored (the caller falls back to
    :func:`candidate_pool`); that answer is cached too, a version's pool never changes.
    """

    def build() -> CandidatePool | None:
        blob = (
            GoalModelVersion.objects.filter(pk=version.pk)
            .values_list("candidate_pool", flat=True)
            .first()
        )
        return None if blob is None else CandidatePool.from_bytes(bytes(blob))

    return _stored_pools.get_or_build(_cache_key(version), build)


def ratings_token() -> tuple[Any, ...]:
    """A cheap fingerprint of the approved rate answers (one aggregate query).

    Their number, the sum and maximum of their ids and the latest review time: approving
    an answer raises the count and the id sum; an answer that stops being approved lowers
    them; a re-review moves the review time. Whatever changes the ratings
    :func:`satisfaction_scores` reads changes the token, short of editing an approved
    answer in place without reviewing it again.

    Two small queries: the rate campaigns' ids, then the aggregate over the answers of
    their HITs, with the status a condition of the aggregates rather than of the
    ``WHERE``. So only the rate answers are read, through the indexed foreign keys, not
    every approved answer: with the campaigns as a subquery, or the status in the
    ``WHERE``, SQLite walks the status index and PostgreSQL scans the whole table (both
    40-50 ms at 100 k build answers instead of a few).
    """
    rate_campaigns = list(Campaign.objects.filter(kind="rate").values_list("id", flat=True))
    if not rate_campaigns:
        return (0, 0, 0, "")
    approved = Q(status=Assignment.Status.APPROVED)
    row = Assignment.objects.filter(hit__campaign_id__in=rate_campaigns).aggregate(
        n=Count("id", filter=approved),
        total=Sum("id", filter=approved),
        last=Max("id", filter=approved),
        reviewed=Max("reviewed_at", filter=approved),
    )
    reviewed = row["reviewed"]
    return (
        int(row["n"] or 0),
        int(row["total"] or 0),
        int(row["last"] or 0),
        reviewed.isoformat() if reviewed else "",
    )


def pool_satisfaction(
    version: GoalModelVersion, pool: CandidatePool
) -> tuple[np.ndarray, np.ndarray]:
    """Satisfaction and rating counts aligned to the pool's rows, as :func:`satisfaction_of`.

    Cached per version and :func:`ratings_token`: the ratings are read again only after an
    approved rate answer came or went. The token is read *before* the ratings, so a rating
    approved in between is at worst read early, never cached under a newer token.

    Returns
    -------
    satisfaction : ndarray of float64, shape (N,)
        Normalised satisfaction in [0, 1]; :data:`NEUTRAL_SATISFACTION` when unrated.
    counts : ndarray of int64, shape (N,)
        Number of ratings (0 when unrated).
    """
    token = ratings_token()

    def build() -> tuple[np.ndarray, np.ndarray]:
        rated = {k: s for k, s in satisfaction_scores().items() if getattr(s, "count", 0) > 0}
        values = pool.align(
            {k: float(s.normalised) for k, s in rated.items()}, NEUTRAL_SATISFACTION
        )
        counts = pool.align({k: int(s.count) for k, s in rated.items()}, 0).astype(np.int64)
        values.flags.writeable = False  # shared between requests
        counts.flags.writeable = False
        return values, counts

    return _satisfaction.get_or_build((*_cache_key(version), token), build)
