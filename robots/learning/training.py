"""Fitting and evaluating a goal model from demonstrations (numpy only, no Django).

The platform side (``robots.services``) turns approved build answers, or synthetic
demonstrations, into the arrays below, and stores what :func:`fit_and_evaluate` returns.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from itertools import chain
from typing import Any

import numpy as np

from crowdplatform.core.grid import COLOURS
from robots.imitation.goal_model import GoalModel
from robots.imitation.pool import CandidatePool

#: A goal model needs demonstrations of at least this many classes (otherwise the class
#: posterior is trivially 1 and nothing is learned about telling classes apart).
MIN_CLASSES = 2
#: Below this many demonstrations no held-out split is made (the metrics say so).
MIN_FOR_HELD_OUT = 10
#: Held-out fraction and seed of the quick evaluation split stored with each version.
TEST_FRACTION = 0.2
SPLIT_SEED = 0
#: Additive smoothing of every table of the goal model (see GoalModel's docstring).
ALPHA = 1.0


class TrainingDataError(ValueError):
    """The demonstrations cannot train a goal model (too few, or a single class)."""


@dataclass(frozen=True)
class TrainingSet:
    """Labelled demonstrations as arrays, plus the key of each row (for candidates)."""

    keys: tuple[str, ...]
    grids: np.ndarray  # (N, 81) uint8 from the platform (any integer dtype works)
    classes: np.ndarray  # (N,) str
    parts: np.ndarray  # (N, 4) str

    def __len__(self) -> int:
        return len(self.keys)


def training_set_from_demonstrations(demos: Iterable[Any]) -> TrainingSet:
    """Arrays from ``hits.datasets.Demonstration``-like objects (key, grid, class_name,
    part_names); the grids as ``uint8`` (a tenth of int64 at 100 k demonstrations)."""
    demos = list(demos)
    if not demos:
        return TrainingSet((), np.zeros((0, 81), np.uint8), np.zeros(0, str), np.zeros((0, 4), str))
    if any(len(d.grid) != 81 for d in demos):
        raise ValueError("every demonstration needs 81 cell codes")
    cells = chain.from_iterable(d.grid for d in demos)
    try:  # uint8 straight from the tuples: no (N, 81) int64 copy on the way
        grids = np.fromiter(cells, dtype=np.uint8, count=81 * len(demos))
    except (OverflowError, ValueError) as exc:
        raise ValueError(f"cell codes must lie in 0..4: {exc}") from exc
    return TrainingSet(
        keys=tuple(str(d.key) for d in demos),
        grids=grids.reshape(len(demos), 81),
        classes=np.asarray([str(d.class_name) for d in demos], dtype=str),
        parts=np.asarray([[str(p or "") for p in d.part_names] for d in demos], dtype=str).reshape(
            len(demos), 4
        ),
    )


def check_training_set(data: TrainingSet) -> None:
    """Raise :class:`TrainingDataError` with a clear message unless ``data`` can train."""
    counts = Counter(data.classes.tolist())
    if len(counts) < MIN_CLASSES:
        found = ", ".join(f"{name} ({n})" for name, n in sorted(counts.items())) or "none"
        raise TrainingDataError(
            f"Too few demonstrations to train a goal model: need approved build answers of "
            f"at least {MIN_CLASSES} classes, found {len(data)} demonstration(s) of "
            f"{len(counts)} class(es): {found}."
        )


def _finite(value: float) -> float | None:
    return None if value is None or not math.isfinite(value) else round(float(value), 6)


def _accuracies(model: GoalModel, data: TrainingSet, rows: np.ndarray) -> dict[str, Any]:
    acc = model.accuracy(data.grids[rows], data.classes[rows], data.parts[rows])
    return {
        "class": _finite(acc["class"]),
        "parts": {c: _finite(v) for c, v in zip(COLOURS, acc["parts"], strict=True)},
        "all_four": _finite(acc["all_four"]),
        "missing": {c: _finite(v) for c, v in zip(COLOURS, acc["missing"], strict=True)},
    }


def held_out_split(n: int) -> tuple[np.ndarray, np.ndarray] | None:
    """``(test, train)`` rows of the seeded held-out split, or None below the minimum."""
    if n < MIN_FOR_HELD_OUT:
        return None
    order = np.random.default_rng(SPLIT_SEED).permutation(n)
    n_test = max(1, round(TEST_FRACTION * n))
    return order[:n_test], order[n_test:]


def fit_and_evaluate(data: TrainingSet, *, alpha: float = ALPHA) -> tuple[GoalModel, dict]:
    """Fit on everything once; measure accuracy on a seeded 80/20 split.

    The held-out probe is ``model.without(test rows)``: the goal model's counts are
    additive, so it has exactly the tables a separate fit on the 80 % would have (same
    metrics), for one pass over the test rows instead of a second fit.

    Returns
    -------
    model : GoalModel
        Fitted on all of ``data``.
    metrics : dict (JSON-serialisable)
        ``n_demonstrations``, ``class_counts``, ``kept_features`` (per colour),
        ``fit_seconds`` and ``held_out``: ``None`` below :data:`MIN_FOR_HELD_OUT`
        demonstrations, else ``{"train", "test", "seed", "class", "parts": {colour},
        "all_four", "missing": {colour}}`` for the model of the 80 % scored on the 20 %
        (``missing``: the colour's part predicted with its blocks hidden, over the test
        demonstrations that use that colour; ``None`` if none does).
    """
    check_training_set(data)
    n = len(data)
    started = time.perf_counter()
    model = GoalModel(alpha=alpha).fit(data.grids, data.classes, data.parts)
    fit_seconds = time.perf_counter() - started
    held_out: dict[str, Any] | None = None
    split = held_out_split(n)
    if split is not None:
        test, train = split
        probe = model.without(data.grids[test], data.classes[test], data.parts[test])
        held_out = {
            "train": int(train.size),
            "test": int(test.size),
            "seed": SPLIT_SEED,
            **_accuracies(probe, data, test),
        }
    metrics: dict[str, Any] = {
        "n_demonstrations": n,
        "class_counts": dict(sorted(Counter(data.classes.tolist()).items())),
        "kept_features": {
            c: int(k.size) for c, k in zip(COLOURS, model.kept_features_, strict=True)
        },
        "alpha": alpha,
        "fit_seconds": round(fit_seconds, 4),
        "held_out": held_out,
    }
    if held_out is None:
        metrics["note"] = (
            f"fewer than {MIN_FOR_HELD_OUT} demonstrations: no held-out accuracy measured"
        )
    return model, metrics


def build_candidate_pool(data: TrainingSet) -> CandidatePool:
    """The candidate pool of a version: the same demonstrations it was fitted on."""
    return CandidatePool.build(data.keys, data.grids, data.classes, data.parts)


def filter_class(data: TrainingSet, class_name: str) -> np.ndarray:
    """Row indices of the demonstrations of ``class_name`` (case-insensitive, trimmed)."""
    wanted = class_name.strip().casefold()
    return np.flatnonzero([c.strip().casefold() == wanted for c in data.classes.tolist()])


def named(values: Sequence[float], names: Sequence[str]) -> dict[str, float]:
    """``{name: probability}`` sorted from the most to the least probable."""
    pairs = sorted(zip(names, values, strict=True), key=lambda kv: (-kv[1], kv[0]))
    return {str(name): float(p) for name, p in pairs}
