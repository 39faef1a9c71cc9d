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


def trained_on(version: GoalModelVersion) -> dict[str, Any]:
    """What a version learned from, as ``/infer/`` and ``/candidates/`` report it."""
    return {
        "source": version.source,
        "specified": None
        if version.source == GoalModelVersion.Source.SYNTHETIC
        else version.specified,
        "campaign_ids": version.campaign_ids,
        "training_size": version.training_size,
    }


def trained_on_text(trained: dict[str, Any] | None) -> str:
    """``trained_on`` in words: "54 fully specified answers (campaign 3)"."""
    if not trained:
        return ""
    n = trained.get("training_size", 0)
    if trained.get("source") == GoalModelVersion.Source.SYNTHETIC:
        return f"{n} synthetic demonstrations"
    kind = {"full": "fully specified", "partial": "partially specified", "any": "approved"}.get(
        trained.get("specified") or "any", "approved"
    )
    ids = trained.get("campaign_ids")
    where = f" (campaign{'s' if len(ids) > 1 else ''} {', '.join(map(str, ids))})" if ids else ""
    return f"{n} {kind} answers{where}"


def serving_goal_model() -> tuple[GoalModelVersion, GoalModel] | None:
    """``(version, model)`` of the serving version, or None while nothing is trained."""
    version = serving_version()
    if version is None:
        return None
    return version, goal_model_load(version)


# ------------------------------------------------------------------ the data
def approved_demonstrations(
    *, campaign_ids: list[int] | None = None, specified: str | None = "full"
) -> list[Any]:
    """Approved build answers as ``hits.datasets.Demonstration`` objects: those of fully
    specified campaigns by default (seed 000 §IV-B), ``"partial"`` ones or both (``None``)
    only when asked."""
    return list(datasets.demonstrations(campaign_ids=campaign_ids, specified=specified))


def specified_filter(specified: str) -> str | None:
    """``GoalModelVersion.specified`` as :func:`hits.datasets.demonstrations` takes it."""
    return None if specified == GoalModelVersion.Specified.ANY else specified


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
        approved_demonstrations(
            campaign_ids=version.campaign_ids, specified=specified_filter(version.specified)
        )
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


# ------------------------------------------------------------- imitation requests
STEP_TITLES = (
    "You built and labelled a model",
    "The robot asks the crowd for demonstrations",
    "Approved answers are rated by the crowd",
    "The robot trains its goal model",
    "The robot infers your goal",
    "Three candidates: you pick one",
    "The robot builds it",
)
#: The step (1..7) a status is working on; DONE is past the last one.
_STEP_OF = {"collecting": 2, "rating": 3, "training": 4, "choosing": 6, "building": 7, "done": 8}


def robots_of(user: Any):
    """The active robot clients a person owns (whom they may act for)."""
    from crowdplatform.accounts.models import RobotClient

    if not getattr(user, "is_authenticated", False):
        return RobotClient.objects.none()
    return RobotClient.objects.filter(owner=user, is_active=True).order_by("name")


def imitation_requests_of(user: Any):
    from robots.learning.models import ImitationRequest

    return ImitationRequest.objects.filter(owner=user).select_related("client")


def imitation_request_of(user: Any, pk: int):
    """The user's request ``pk`` or None (another person's request looks the same)."""
    return imitation_requests_of(user).filter(pk=pk).first()


def _step_reached(request: Any) -> int:
    if request.status != "failed":
        return _STEP_OF[request.status]
    reached = [_STEP_OF[s] for s in (request.history or {}) if s in _STEP_OF]
    return max(reached, default=2)


def _campaign_state(campaign: Any) -> dict[str, Any] | None:
    if campaign is None:
        return None
    from hits.selectors import progress_of

    return {
        "id": campaign.pk,
        "title": campaign.title,
        "status": campaign.status,
        "progress": progress_of(campaign),
    }


def imitation_state(request: Any) -> dict[str, Any]:
    """Everything the user's page shows (and the scenario reads), as JSON-ready data."""
    from robots.jobs.models import RobotJob

    reached = _step_reached(request)
    failed = request.status == "failed"
    steps = []
    for n, title in enumerate(STEP_TITLES, start=1):
        if n < reached:
            state = "done"
        elif n == reached:
            state = "failed" if failed else "current"
        else:
            state = "waiting"
        steps.append({"n": n, "title": title, "state": state})
    version = None
    if request.goal_model_id:
        v = GoalModelVersion.objects.defer(*LARGE_FIELDS).filter(pk=request.goal_model_id).first()
        if v is not None:
            held = (v.metrics or {}).get("held_out") or {}
            version = {
                "version": v.version,
                "status": v.status,
                "trained_on": trained_on(v),
                "trained_on_text": trained_on_text(trained_on(v)),
                "held_out_class_accuracy": held.get("class"),
                "error": v.error,
            }
    practice = None
    if request.practice_builds:
        jobs = RobotJob.objects.filter(
            client_id=request.client_id, key__startswith=f"imitation:{request.pk}:practice:"
        )
        practice = {
            "asked": request.practice_builds,
            "dispatched": jobs.count(),
            "finished": jobs.filter(status__in=RobotJob.FINISHED).count(),
        }
    job = None
    if request.job_id:
        j = RobotJob.objects.filter(pk=request.job_id).first()
        if j is not None:
            outcome = j.outcome or {}
            job = {
                "id": j.pk,
                "status": j.status,
                "progress": j.progress,
                "outcome": {k: v for k, v in outcome.items() if k != "blocks"},
                "blocks": outcome.get("blocks", []),
                "has_render": isinstance(outcome.get("render_image_id"), int),
            }
    difficulty = None
    if request.difficulty_model_id:
        dm = request.difficulty_model
        difficulty = {
            "n_builds": dm.n_builds,
            "failure_rate": dm.failure_rate,
            "wins": dm.wins,
            "learned": (dm.comparison or {}).get("learned"),
            "hand_set": (dm.comparison or {}).get("hand_set"),
            "constant": (dm.comparison or {}).get("constant"),
        }
    inference = request.inference or None
    return {
        "id": request.pk,
        "status": request.status,
        "status_label": request.get_status_display(),
        "step": min(reached, 7),
        "steps": steps,
        "robot": {"id": request.client_id, "name": request.client.name},
        "builder": request.builder,
        "grid": request.grid,
        "class_name": request.class_name,
        "part_names": request.part_names,
        "distractors": request.distractors,
        "build_campaign": _campaign_state(request.build_campaign),
        "rate_campaign": _campaign_state(request.rate_campaign),
        "goal_model": version,
        "practice": practice,
        "inference": inference,
        "candidates": (request.candidates or {}).get("candidates"),
        "candidate_class": (request.candidates or {}).get("class_name"),
        "chosen": request.chosen or None,
        "job": job,
        "difficulty": difficulty,
        "error": request.error,
        "history": request.history,
    }
