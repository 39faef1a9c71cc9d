"""Writes (and the inference the API serves) for goal-based imitation (seed 000, issue 6).

Training a goal model:

* :func:`goal_model_training_request` creates a version in status ``training`` and enqueues
  :func:`robots.learning.tasks.goal_model_train_task` for it (the API and the admin use this);
* :func:`goal_model_version_train` does the work for one version: read the demonstrations,
  fit once, evaluate on a quick 80/20 split (the probe is the fit minus the test rows),
  build the candidate pool of the same demonstrations, store both. It stores with a conditional update
  (``status == training``), so a redelivered task cannot overwrite a stored version;
* :func:`goal_model_train` does both synchronously (management command, demo, tests) and
  raises :class:`TrainingDataError` when the demonstrations cannot train a model.

While a version trains, or after it failed, the newest ``ready`` version keeps serving.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from datetime import timedelta
from typing import Any

import numpy as np
from celery.exceptions import SoftTimeLimitExceeded
from django.conf import settings
from django.db import DatabaseError, IntegrityError, transaction
from django.db.models import Max
from django.utils import timezone

from crowdplatform.celery import app as celery_app
from crowdplatform.core.grid import COLOURS
from crowdplatform.webhooks.services import delivery_create
from robots.imitation.goal_model import parse_missing
from robots.imitation.search import SCORE_WEIGHTS, SCORES, difficulty, rank, visual_distance
from robots.learning import selectors
from robots.learning.models import GoalModelVersion
from robots.learning.training import (
    TrainingDataError,
    build_candidate_pool,
    check_training_set,
    filter_class,
    fit_and_evaluate,
    named,
)

logger = logging.getLogger(__name__)

__all__ = [
    "DEFAULT_SYNTHETIC",
    "NoDemonstrationsOfClass",
    "NoServingModel",
    "TrainingDataError",
    "candidates_find",
    "candidates_find_without_pool",
    "goal_infer",
    "goal_model_train",
    "goal_model_training_request",
    "goal_model_version_fail",
    "goal_model_version_train",
]

#: Arguments of robots.imitation.synthetic.make_demonstrations for synthetic versions.
DEFAULT_SYNTHETIC = {"n_per_class": 40, "random_state": 0}


class NoServingModel(Exception):
    """No goal model has been trained yet (the API answers 409)."""


class NoDemonstrationsOfClass(Exception):
    """The serving version's demonstrations contain no model of the requested class."""


def train_time_limit() -> int:
    """Hard time limit (seconds) of one training task; ``IMITATION_TRAIN_TIME_LIMIT``."""
    return int(settings.IMITATION_TRAIN_TIME_LIMIT)


def _campaign_ids(campaign_ids: Iterable[int] | None) -> list[int] | None:
    if campaign_ids is None:
        return None
    ids = sorted({int(i) for i in campaign_ids})
    if not ids:
        raise ValueError("campaign_ids must name at least one campaign (or be None for all)")
    return ids


def _version_create(**fields: Any) -> GoalModelVersion:
    """Insert a version with the next number; the unique constraint settles races."""
    for attempt in range(5):
        try:
            with transaction.atomic():
                latest = GoalModelVersion.objects.aggregate(m=Max("version"))["m"] or 0
                return GoalModelVersion.objects.create(version=latest + 1, **fields)
        except IntegrityError:
            if attempt == 4:
                raise
    raise AssertionError("unreachable")


def _abandon_stale() -> None:
    """Versions stuck in ``training`` far beyond the task's time limit are marked failed."""
    cutoff = timezone.now() - timedelta(seconds=2 * train_time_limit())
    GoalModelVersion.objects.filter(
        status=GoalModelVersion.Status.TRAINING, created_at__lt=cutoff
    ).update(
        status=GoalModelVersion.Status.FAILED,
        error="abandoned: training did not finish within twice the task's time limit",
    )


def _specified_check(specified: str) -> str:
    if specified not in GoalModelVersion.Specified.values:
        raise ValueError(f"specified must be one of {', '.join(GoalModelVersion.Specified.values)}")
    return specified


def goal_model_training_request(
    *,
    campaign_ids: Iterable[int] | None = None,
    source: str = GoalModelVersion.Source.APPROVED,
    synthetic: dict[str, int] | None = None,
    specified: str = GoalModelVersion.Specified.FULL,
    requested_by: Any = None,
    requested_by_client: Any = None,
) -> GoalModelVersion:
    """Create a version in status ``training`` and enqueue its training after commit.

    ``specified``: approved versions learn from fully specified build answers unless
    asked otherwise (``"partial"`` or ``"any"``; seed 000 §IV-B uses system-specified
    data only).

    Idempotent-ish: while a version with the same source and campaigns is still training,
    that version is returned instead of queueing a second identical run.
    """
    specified = _specified_check(specified)
    ids = _campaign_ids(campaign_ids)
    if source == GoalModelVersion.Source.SYNTHETIC:
        synthetic = {**DEFAULT_SYNTHETIC, **(synthetic or {})}
        ids = None
    else:
        synthetic = None
    _abandon_stale()
    for pending in GoalModelVersion.objects.filter(
        status=GoalModelVersion.Status.TRAINING, source=source, specified=specified
    ).defer("parameters"):
        if pending.campaign_ids == ids and pending.synthetic == synthetic:
            return pending
    version = _version_create(
        source=source,
        campaign_ids=ids,
        synthetic=synthetic,
        specified=specified,
        requested_by=requested_by if getattr(requested_by, "pk", None) else None,
    )
    if requested_by_client is not None:
        GoalModelVersion.objects.filter(pk=version.pk).update(
            requested_by_client=requested_by_client
        )
    hard = train_time_limit()
    transaction.on_commit(
        lambda: celery_app.signature("learning.train_goal_model").apply_async(
            kwargs={"version_id": version.pk}, time_limit=hard, soft_time_limit=max(1, hard - 30)
        )
    )
    return version


def _trained_event(version_id: int) -> None:
    """The ``goal_model.trained`` webhook to the robot that asked, in the caller's
    transaction (written with the status change; delivered after commit)."""
    version = (
        GoalModelVersion.objects.defer("parameters")
        .select_related("requested_by_client")
        .filter(pk=version_id)
        .first()
    )
    client = version.requested_by_client if version is not None else None
    if client is None or not client.webhook_url:
        return
    delivery_create(
        client=client,
        event="goal_model.trained",
        subject=f"goal_model:{version.version}",
        url=client.webhook_url,
        data={
            "goal_model": {
                "version": version.version,
                "status": version.status,
                "training_size": version.training_size,
                "held_out": (version.metrics or {}).get("held_out"),
                "error": version.error,
            }
        },
    )


def goal_model_version_fail(*, version_id: int, error: str) -> None:
    """Mark a version that is still training as failed, with the reason."""
    with transaction.atomic():
        failed = GoalModelVersion.objects.filter(
            pk=version_id, status=GoalModelVersion.Status.TRAINING
        ).update(status=GoalModelVersion.Status.FAILED, error=error[:2000], trained_at=None)
        if failed:
            _trained_event(version_id)


def goal_model_version_train(*, version_id: int) -> GoalModelVersion | None:
    """Train and store one version; a version no longer ``training`` is left alone.

    Too few demonstrations mark the version ``failed`` with the reason (returned, not
    raised). Database errors and soft time limits propagate untouched (the task retries
    or records the timeout); any other error marks the version failed and propagates.
    """
    version = GoalModelVersion.objects.defer("parameters").filter(pk=version_id).first()
    if version is None or version.status != GoalModelVersion.Status.TRAINING:
        return version
    try:
        data = selectors.training_set_of(version)
        check_training_set(data)
        model, metrics = fit_and_evaluate(data)
        parameters = model.to_dict()
        pool: bytes | None = build_candidate_pool(data).to_bytes()
    except TrainingDataError as exc:
        goal_model_version_fail(version_id=version.pk, error=str(exc))
    except (DatabaseError, SoftTimeLimitExceeded):
        raise  # retried, or recorded as a timeout, by the task
    except Exception as exc:
        logger.exception("goal model v%s failed to train", version.version)
        goal_model_version_fail(version_id=version.pk, error=f"{type(exc).__name__}: {exc}")
        raise
    else:
        metrics["source"] = version.source
        if version.source == GoalModelVersion.Source.APPROVED:
            metrics["specified"] = version.specified
        if pool is not None:
            metrics["candidate_pool"] = {"demonstrations": len(data), "bytes": len(pool)}
        with transaction.atomic():
            GoalModelVersion.objects.filter(
                pk=version.pk, status=GoalModelVersion.Status.TRAINING
            ).update(
                status=GoalModelVersion.Status.READY,
                parameters=parameters,
                candidate_pool=pool,
                training_size=len(data),
                metrics=metrics,
                error="",
                trained_at=timezone.now(),
            )
            _trained_event(version.pk)
    # None if someone deleted the version meanwhile (the admin may)
    return GoalModelVersion.objects.defer("parameters").filter(pk=version.pk).first()


def goal_model_train(
    *,
    campaign_ids: Iterable[int] | None = None,
    source: str = GoalModelVersion.Source.APPROVED,
    synthetic: dict[str, int] | None = None,
    specified: str = GoalModelVersion.Specified.FULL,
    requested_by: Any = None,
) -> GoalModelVersion:
    """Train a new version now, in this process, and return it (status ``ready``);
    ``specified`` as in :func:`goal_model_training_request`.

    Raises
    ------
    TrainingDataError
        Too few demonstrations (fewer than two classes); the failed version is kept with
        the reason, and the previous ready version keeps serving.
    """
    ids = _campaign_ids(campaign_ids)
    if source == GoalModelVersion.Source.SYNTHETIC:
        synthetic, ids = {**DEFAULT_SYNTHETIC, **(synthetic or {})}, None
    else:
        synthetic = None
    version = _version_create(
        source=source,
        campaign_ids=ids,
        synthetic=synthetic,
        specified=_specified_check(specified),
        requested_by=requested_by if getattr(requested_by, "pk", None) else None,
    )
    trained = goal_model_version_train(version_id=version.pk)
    if trained is None:
        raise TrainingDataError(f"goal model v{version.version} was deleted while training")
    if trained.status == GoalModelVersion.Status.FAILED:
        raise TrainingDataError(trained.error)
    return trained


# ------------------------------------------------------------------ inference
def _serving(version: GoalModelVersion | None = None) -> tuple[GoalModelVersion, Any]:
    """The serving version and its model, or ``version`` (a ready one) and its model."""
    if version is not None:
        return version, selectors.goal_model_load(version)
    serving = selectors.serving_goal_model()
    if serving is None:
        raise NoServingModel(
            "No goal model has been trained yet: POST /api/v1/imitation/train/ "
            "(or run manage.py train_goal_model) first."
        )
    return serving


def goal_infer(
    *,
    grid: Iterable[int],
    missing: Iterable[int | str] = (),
    version: GoalModelVersion | None = None,
) -> dict[str, Any]:
    """Class and part-name marginals and the MPE of one grid under the serving model
    (or under ``version``, a ready one: an imitation request uses its own).

    ``missing`` colours have their blocks ignored (missing-part prediction).
    ``trained_on`` says what the model learned from (source, specified, size).
    """
    version, model = _serving(version)
    x = np.asarray(list(grid), dtype=np.int64).reshape(1, 81)
    mask = parse_missing(list(missing))
    missing_names = [c for c, m in zip(COLOURS, mask, strict=True) if m]
    proba = model.predict_proba(x, missing=missing_names)
    explanation = model.mpe(x, missing=missing_names)[0]
    return {
        "model_version": version.version,
        "trained_on": selectors.trained_on(version),
        "class": named(proba["class"][0], model.classes_.tolist()),
        "parts": {
            colour: named(proba["parts"][k][0], model.part_names_[k].tolist())
            for k, colour in enumerate(COLOURS)
        },
        "mpe": {
            "class": explanation["class"],
            "parts": dict(zip(COLOURS, explanation["parts"], strict=True)),
            "probability": float(np.exp(explanation["log_prob"])),
        },
        "missing": missing_names,
    }


def candidates_find(
    *,
    grid: Iterable[int],
    class_name: str | None = None,
    version: GoalModelVersion | None = None,
    learned_difficulty: Any = None,
) -> dict[str, Any]:
    """The scenario's three candidates for the user's model ``grid`` (seed 000, §IV-C).

    ``version``: a ready version to search instead of the serving one.
    ``learned_difficulty``: a fitted :class:`robots.sim.difficulty.LearnedDifficulty`;
    the ``d`` candidate is then the argmin of the learned P(failure) instead of the
    hand-set d (sd and vd keep the hand-set d; a version without a stored pool always
    uses the hand-set d). Each candidate says which difficulty chose it
    (``difficulty_source``).

    Among the serving version's demonstrations of ``class_name`` (inferred as the most
    probable class of ``grid`` when not given), the argmin of each score: ``d``
    (difficulty), ``sd`` (difficulty and crowd satisfaction; unrated = neutral 0.5) and
    ``vd`` (difficulty and visual distance to ``grid``).

    The demonstrations are those the version was trained on, searched in the candidate
    pool stored with it (loaded once per process), with the ratings aligned to it (read
    again only when an approved rate answer came or went). A version trained before pools
    were stored searches its demonstrations as read now
    (:func:`candidates_find_without_pool`); both give the same answer on the same data.
    """
    version, model = _serving(version)
    z, class_name, inferred_probability = _goal_class(model, grid, class_name)
    pool = selectors.stored_candidate_pool(version)
    if pool is None:  # an old version: searched as read now, with the hand-set d
        return _candidates_from_demonstrations(version, z, class_name, inferred_probability)
    rows = pool.rows_of(class_name)
    if rows.size == 0:
        raise _no_demonstrations(version, class_name, pool.class_names.tolist())
    satisfaction, rated = selectors.pool_satisfaction(version, pool)
    answer = pool.query(z, class_name, satisfaction, satisfaction_range=(0.0, 1.0))
    candidates = [
        {
            "score": c.score,
            "key": c.key,
            "grid": c.grid,
            "class_name": c.class_name,
            "part_names": dict(zip(COLOURS, c.part_names, strict=True)),
            "scores": c.scores,
            "difficulty": c.difficulty,
            "satisfaction": c.satisfaction,
            "ratings": int(rated[c.row]),
            "visual_distance": c.visual_distance,
            "difficulty_source": "hand_set",
        }
        for c in answer.candidates
    ]
    if learned_difficulty is not None:
        candidates[0] = _learned_d_candidate(pool, rows, z, satisfaction, rated, learned_difficulty)
    return {
        "model_version": version.version,
        "trained_on": selectors.trained_on(version),
        "class_name": class_name,
        "class_inferred": inferred_probability is not None,
        "class_probability": inferred_probability,
        "pool_size": int(rows.size),
        "candidates": candidates,
    }


def _learned_d_candidate(
    pool: Any, rows: np.ndarray, z: np.ndarray, satisfaction: Any, rated: Any, learned: Any
) -> dict[str, Any]:
    """The ``d`` candidate chosen by the learned difficulty: the class's demonstration
    with the lowest predicted P(failure) (first of equal minima); its scores are still
    reported with the hand-set d, next to ``learned_difficulty``."""
    grids = pool.grids[rows].astype(np.int64)
    p_fail = np.asarray(learned.difficulty(grids), dtype=np.float64)
    i = int(np.argmin(p_fail))
    row = int(rows[i])
    grid_i = grids[i]
    d = float(pool.difficulty[row])
    v = int(visual_distance(grid_i[None, :], z)[0])
    n_total = int(np.count_nonzero(grid_i)) + int(np.count_nonzero(z))
    w_d, w_s = SCORE_WEIGHTS["sd"]
    w_dv, w_v = SCORE_WEIGHTS["vd"]
    sat = float(satisfaction[row])
    return {
        "score": "d",
        "key": pool.key(row),
        "grid": grid_i.tolist(),
        "class_name": str(pool.class_names[pool.class_ids[row]]),
        "part_names": dict(
            zip(
                COLOURS,
                (str(pool.part_names[k][pool.part_ids[row, k]]) for k in range(len(COLOURS))),
                strict=True,
            )
        ),
        "scores": {
            "d": d,
            "sd": w_d * d + w_s * (1.0 - sat),
            "vd": w_dv * d + w_v * (v / max(n_total, 1)),
        },
        "difficulty": d,
        "satisfaction": sat,
        "ratings": int(rated[row]),
        "visual_distance": v,
        "difficulty_source": "learned",
        "learned_difficulty": float(p_fail[i]),
    }


def candidates_find_without_pool(
    *, grid: Iterable[int], class_name: str | None = None
) -> dict[str, Any]:
    """:func:`candidates_find` over the demonstrations and ratings as read now, every
    request (the path of versions without a stored pool; kept as the reference)."""
    version, model = _serving()
    z, class_name, inferred_probability = _goal_class(model, grid, class_name)
    return _candidates_from_demonstrations(version, z, class_name, inferred_probability)


def _goal_class(
    model: Any, grid: Iterable[int], class_name: str | None
) -> tuple[np.ndarray, str, float | None]:
    """The user's grid (81 int64), the class to imitate and, if inferred, its probability."""
    z = np.asarray(list(grid), dtype=np.int64).reshape(81)
    if class_name:
        return z, class_name, None
    proba = model.predict_proba(z[None, :])["class"][0]
    best = int(np.argmax(proba))
    return z, str(model.classes_[best]), float(proba[best])


def _no_demonstrations(
    version: GoalModelVersion, class_name: str, known: Iterable[str]
) -> NoDemonstrationsOfClass:
    return NoDemonstrationsOfClass(
        f"No demonstrations of class {class_name!r} in goal model v{version.version}'s "
        f"data; known classes: {', '.join(sorted(set(known))) or 'none'}."
    )


def _candidates_from_demonstrations(
    version: GoalModelVersion, z: np.ndarray, class_name: str, inferred_probability: float | None
) -> dict[str, Any]:
    pool = selectors.candidate_pool(version)
    rows = filter_class(pool, class_name)
    if rows.size == 0:
        raise _no_demonstrations(version, class_name, pool.classes.tolist())
    grids = pool.grids[rows]
    keys = tuple(pool.keys[i] for i in rows)
    satisfaction, rated = selectors.satisfaction_of(keys)
    rankings = {
        score: rank(grids, score, z=z, satisfaction=satisfaction, satisfaction_range=(0.0, 1.0))
        for score in SCORES
    }
    d = difficulty(grids)
    v = visual_distance(grids, z)
    candidates = []
    for score in SCORES:
        i = int(rankings[score].order[0])
        candidates.append(
            {
                "score": score,
                "key": keys[i],
                "grid": grids[i].tolist(),
                "class_name": str(pool.classes[rows[i]]),
                "part_names": dict(zip(COLOURS, pool.parts[rows[i]].tolist(), strict=True)),
                "scores": {s: float(rankings[s].scores[i]) for s in SCORES},
                "difficulty": float(d[i]),
                "satisfaction": float(satisfaction[i]),
                "ratings": int(rated[i]),
                "visual_distance": int(v[i]),
                "difficulty_source": "hand_set",
            }
        )
    return {
        "model_version": version.version,
        "trained_on": selectors.trained_on(version),
        "class_name": class_name,
        "class_inferred": inferred_probability is not None,
        "class_probability": inferred_probability,
        "pool_size": int(rows.size),
        "candidates": candidates,
    }
