"""PURE: seed 002's Table I (submission accuracy of outline, grouping and model-evaluation
HITs, without and with a qualification test) with simulated workers, judged by the
platform's own quality code (:mod:`crowdplatform.quality.geometry`, ``partition``,
``grading``).

Seed 002 verified every submission by hand and sorted it into good, minor errors and bad.
Here every simulated submission is judged automatically against the truth the simulation
drew -- an outline by its IoU with the true object (:func:`geometry.iou` of the rasterised
polygons), a grouping by its adjusted Rand index with the true partition, a model
evaluation by the rank correlation of its grades with the models' true quality, and
trivial work (no polygon, one bin for all, one grade for all) is bad, as the platform's
automatic rules say.

The workers (calibrated from the paper, stated here): each worker is *careful*, *minor*
(understands the task, makes visible mistakes) or *careless* (spam, blank or random work),
in the shares of Table I's rows without qualification -- so the "none" rows are the
calibration and reproduce up to noise. The qualification rows are a prediction: before
working, every worker takes the platform's kind of qualification test, a 5-question
multiple-choice test on the instructions (seed 002: "simple multiple choice tests
measuring that the workers understand the instructions"), passed with 4 right; careful
workers answer each question right with probability 0.95, minor ones 0.85, careless ones
guess among 4 choices. Only those who pass work.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from crowdplatform.quality.geometry import iou, rasterize_polygon
from crowdplatform.quality.grading import trivial_grading
from crowdplatform.quality.partition import partition_ari
from robots.reproduce.base import Outcome, Progress, Row, pyplot

#: Table I of seed 002: kind -> condition -> (good, minor errors, bad) in %.
PAPER = {
    "outline": {"none": (76.98, 2.44, 20.58), "qualification": (100.0, 0.0, 0.0)},
    "group": {"none": (77.95, 11.81, 10.24), "qualification": (93.30, 6.67, 0.0)},
    "grade": {"none": (46.99, 9.04, 43.98)},
}
#: The automatic verdicts' thresholds (the paper's reviewers' criteria are not given).
THRESHOLDS = {"outline": (0.8, 0.5), "group": (0.9, 0.6), "grade": (0.7, 0.2)}
TYPES = ("careful", "minor", "careless")
ANSWER_RIGHT = {"careful": 0.95, "minor": 0.85, "careless": 0.25}
QUESTIONS, PASS_MARK = 5, 4

W, H = 200, 150


def _blob(rng: np.random.Generator) -> np.ndarray:
    cx, cy = rng.uniform(60, 140), rng.uniform(45, 105)
    k = int(rng.integers(6, 11))
    angles = np.sort(rng.uniform(0, 2 * math.pi, k))
    radius = rng.uniform(18, 35) * rng.uniform(0.75, 1.0, k)
    return np.stack([cx + radius * np.cos(angles), cy + radius * np.sin(angles)], axis=1)


def _outline(kind: str, truth: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
    if kind == "careful":
        return truth + rng.normal(0, 1.2, truth.shape)
    if kind == "minor":
        out = truth + rng.normal(0, 2.0, truth.shape)
        centre = truth.mean(axis=0)
        share = rng.uniform(0.25, 0.45)  # a part of the object left out or overshot
        idx = rng.choice(len(out), size=max(1, int(share * len(out))), replace=False)
        out[idx] = centre + (out[idx] - centre) * rng.choice([0.35, 1.8])
        return out
    roll = rng.random()
    if roll < 0.4:
        return None  # blank
    if roll < 0.7:
        return np.array([[0, 0], [W, 0], [W, H], [0, H]], dtype=float)  # the whole image
    return _blob(rng) + rng.uniform(-60, 60, 2)  # some other region


def _judge(kind: str, score: float | None) -> str:
    good, minor = THRESHOLDS[kind]
    if score is None or not math.isfinite(score):
        return "bad"
    return "good" if score >= good else ("minor" if score >= minor else "bad")


def _outline_score(kind: str, rng: np.random.Generator) -> float | None:
    truth = _blob(rng)
    answer = _outline(kind, truth, rng)
    if answer is None:
        return None
    return iou(
        rasterize_polygon(answer, H, W, subsample=1), rasterize_polygon(truth, H, W, subsample=1)
    )


def _group_score(kind: str, rng: np.random.Generator) -> float | None:
    objects = int(rng.integers(3, 5))
    crops = list(range(20))
    truth_labels = rng.integers(0, objects, 20)
    truth = [[c for c in crops if truth_labels[c] == o] for o in range(objects)]
    labels = truth_labels.copy()
    if kind == "careful":
        if rng.random() < 0.15:
            labels[rng.integers(0, 20)] = rng.integers(0, objects)
    elif kind == "minor":
        moved = rng.choice(20, size=int(rng.integers(2, 4)), replace=False)
        labels[moved] = (labels[moved] + 1) % objects
    else:
        if rng.random() < 0.5:
            return None  # every crop in one bin: trivial
        labels = rng.integers(0, objects, 20)
    answer = [[c for c in crops if labels[c] == o] for o in range(objects)]
    return partition_ari([b for b in answer if b], [b for b in truth if b])


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    ra = np.argsort(np.argsort(a)).astype(float)
    rb = np.argsort(np.argsort(b)).astype(float)
    if ra.std() == 0 or rb.std() == 0:
        return float("nan")
    return float(np.corrcoef(ra, rb)[0, 1])


def _grade_score(kind: str, rng: np.random.Generator) -> float | None:
    quality = rng.uniform(1, 10, 4)
    if kind == "careless":
        grades = (
            np.full(4, float(rng.integers(1, 11)))
            if rng.random() < 0.5
            else rng.integers(1, 11, 4).astype(float)
        )
    else:
        noise = 0.7 if kind == "careful" else 2.5
        grades = np.clip(np.round(quality + rng.normal(0, noise, 4)), 1, 10)
    if trivial_grading(grades.tolist()) is not None:
        return None
    return _spearman(grades, quality)


SCORERS = {"outline": _outline_score, "group": _group_score, "grade": _grade_score}


def _passes(kind: str, rng: np.random.Generator) -> bool:
    return int((rng.random(QUESTIONS) < ANSWER_RIGHT[kind]).sum()) >= PASS_MARK


def _run(
    task: str,
    condition: str,
    n_workers: int,
    per_worker: int,
    rng: np.random.Generator,
    crowd: str = "calibrated",
) -> dict[str, Any]:
    good, minor, bad = PAPER[task]["none"]
    if crowd == "harsh":  # twice the careless workers, taken from the careful ones
        good, bad = good - bad, 2 * bad
    shares = np.array([max(good, 1.0), minor, bad])
    shares = shares / shares.sum()  # Table I rows are rounded
    counts = {"good": 0, "minor": 0, "bad": 0}
    taken = 0
    for _ in range(n_workers):
        kind = TYPES[int(rng.choice(3, p=shares))]
        if condition == "qualification" and not _passes(kind, rng):
            continue
        taken += 1
        for _ in range(per_worker):
            counts[_judge(task, SCORERS[task](kind, rng))] += 1
    total = max(sum(counts.values()), 1)
    return {
        "workers": n_workers,
        "qualified": taken,
        "submissions": sum(counts.values()),
        "percent": {k: 100.0 * v / total for k, v in counts.items()},
    }


def table1(
    *, seed: int, quick: bool, out_dir: Path, progress: Progress, crowd: str = "calibrated"
) -> Outcome:
    rng = np.random.default_rng(seed)
    # seed 002 ran subsets of 100 outline and 140 grouping tasks with qualification
    n_workers, per_worker = (60, 3) if quick else (400, 5)
    rows: list[Row] = []
    results: dict[str, Any] = {}
    for task, conditions in PAPER.items():
        for condition, paper in conditions.items():
            progress(f"table1: {task}, {condition}")
            r = _run(task, condition, n_workers, per_worker, rng, crowd)
            results[f"{task}/{condition}"] = r
            for label, value, ours in zip(
                ("good", "minor errors", "bad"), paper, ("good", "minor", "bad"), strict=True
            ):
                rows.append(
                    Row(
                        f"{task}, {condition}: {label}",
                        value,
                        round(r["percent"][ours], 2),
                        "%",
                        "calibration" if condition == "none" else "prediction",
                    )
                )
    figure = out_dir / "seed002-table1.png"
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.6), dpi=110)
    labels = list(results)
    x = np.arange(len(labels))
    for j, (name, colour) in enumerate(
        (("good", "tab:green"), ("minor", "tab:orange"), ("bad", "tab:red"))
    ):
        ours = [results[k]["percent"][name] for k in labels]
        paper = [PAPER[k.split("/")[0]][k.split("/")[1]][j] for k in labels]
        ax.bar(x + (j - 1) * 0.27, ours, 0.27, color=colour, label=f"{name} (ours)")
        ax.scatter(x + (j - 1) * 0.27, paper, color="black", marker="_", s=120, zorder=3)
    ax.set_xticks(x, [k.replace("/", "\n") for k in labels], fontsize=8)
    ax.set_ylabel("% of submissions (black: paper)")
    ax.set_title("seed 002 Table I, simulated workers judged by the platform", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(figure)
    plt.close(fig)
    return Outcome(
        "seed002-table1",
        "submission accuracy without and with a qualification test (seed 002 Table I)",
        rows,
        data=results,
        files=[str(figure)],
        assumptions=[
            "worker types in the shares of Table I's rows without qualification (calibration)",
            f"a 5-question instruction test passed with {PASS_MARK} right; careful workers "
            "answer each right with p 0.95, minor 0.85, careless ones guess (1 in 4)",
            "verdicts: outline IoU >= 0.8 good, >= 0.5 minor; grouping ARI >= 0.9 / 0.6; "
            "model evaluation rank correlation >= 0.7 / 0.2; trivial work bad",
        ],
    )
