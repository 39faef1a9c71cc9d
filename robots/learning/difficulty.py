"""A robot's learned task difficulty, fitted on its own build outcomes (seed 000's future
work: "self-learning of heuristic measures of task-difficulty").

Every ``build_model`` job a robot finishes stores the model it was asked to build
(``payload["grid"]``) and whether the build succeeded (``outcome["success"]``, as the
simulated arm reports it, :class:`robots.sim.arm.BuildReport`). :func:`difficulty_model_fit`
reads those outcomes, compares :class:`robots.sim.difficulty.LearnedDifficulty` with the
paper's hand-set ``d = w_n d_n + w_b d_b`` on held-out builds (log-loss and ROC AUC,
:func:`robots.sim.difficulty.evaluate_outcomes`) and stores the result as a
:class:`~robots.learning.models.DifficultyModel`.

The ``d`` candidate of an imitation request uses the learned model only when it *wins*:
lower held-out log-loss **and** higher held-out AUC than the hand-set d, and
``IMITATION_LEARNED_DIFFICULTY`` is on (:func:`learned_difficulty_for`). Otherwise d stays
the paper's.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from django.conf import settings

from crowdplatform.accounts.models import RobotClient
from robots.jobs.models import RobotJob
from robots.learning.models import DifficultyModel
from robots.sim.difficulty import LearnedDifficulty, evaluate_outcomes

#: Fewest finished builds a fit needs (fewer: nothing is fitted).
MIN_BUILDS = 8
#: Share of the builds held out, and the random splits averaged.
TEST_FRACTION = 0.3
N_SPLITS = 10


def build_outcomes(*, client: RobotClient) -> tuple[np.ndarray, np.ndarray]:
    """``(grids (N, 81), failed (N,))`` of the robot's finished build jobs, oldest first.

    A job counts when its payload has an 81-cell ``grid`` and its outcome a boolean
    ``success`` (a failed job without one, e.g. a lapsed lease, says nothing about the
    model's difficulty).
    """
    grids, failed = [], []
    jobs = RobotJob.objects.filter(
        client=client,
        kind=RobotJob.Kind.BUILD_MODEL,
        status__in=(RobotJob.Status.DONE, RobotJob.Status.FAILED),
    ).order_by("finished_at", "id")
    for payload, outcome in jobs.values_list("payload", "outcome"):
        grid = (payload or {}).get("grid") if isinstance(payload, dict) else None
        success = (outcome or {}).get("success") if isinstance(outcome, dict) else None
        if not isinstance(success, bool) or not isinstance(grid, list) or len(grid) != 81:
            continue
        if not all(isinstance(c, int) and 0 <= c <= 4 for c in grid):
            continue
        grids.append(grid)
        failed.append(0 if success else 1)
    return np.asarray(grids, dtype=np.int64).reshape(-1, 81), np.asarray(failed, dtype=np.int64)


def _finite(value: Any) -> Any:
    if isinstance(value, float):
        return None if not math.isfinite(value) else round(value, 6)
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def wins(comparison: dict[str, Any]) -> bool:
    """Whether the learned model beat the hand-set d by both measures."""
    learned, hand = comparison.get("learned") or {}, comparison.get("hand_set") or {}
    try:
        better_loss = float(learned["log_loss"]) < float(hand["log_loss"])
        better_auc = float(learned["auc"]) > float(hand["auc"])
    except (KeyError, TypeError, ValueError):
        return False
    return bool(better_loss and better_auc)


def difficulty_model_fit(*, client: RobotClient, seed: int = 0) -> DifficultyModel | None:
    """Fit and store the robot's learned difficulty; None below :data:`MIN_BUILDS` builds
    or when every build had the same outcome (nothing to learn from)."""
    grids, failed = build_outcomes(client=client)
    if grids.shape[0] < MIN_BUILDS or failed.min() == failed.max():
        return None
    report = evaluate_outcomes(
        grids, failed, test_fraction=TEST_FRACTION, n_splits=N_SPLITS, random_state=seed
    )
    comparison = _finite(
        {
            key: report[key]
            for key in ("n_splits", "n_train", "n_test", "learned", "hand_set", "constant")
            if key in report
        }
        | {"winner": report["winner"], "coefficients": report["coefficients"]}
    )
    return DifficultyModel.objects.create(
        client=client,
        n_builds=int(grids.shape[0]),
        failure_rate=float(failed.mean()),
        comparison=comparison,
        parameters=report["model"],
        wins=wins(comparison),
    )


def latest_difficulty_model(*, client: RobotClient) -> DifficultyModel | None:
    return DifficultyModel.objects.filter(client=client).order_by("-created_at", "-id").first()


def learned_difficulty_for(model: DifficultyModel | None) -> LearnedDifficulty | None:
    """The fitted model the ``d`` candidate uses, or None (hand-set d): only a model that
    won, and only while ``IMITATION_LEARNED_DIFFICULTY`` is on."""
    if model is None or not model.wins or not settings.IMITATION_LEARNED_DIFFICULTY:
        return None
    return LearnedDifficulty.from_dict(model.parameters)
