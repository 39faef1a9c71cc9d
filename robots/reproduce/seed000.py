"""PURE: seed 000's experiments (§V-B to §V-D) on the simulated crowd of
:mod:`robots.sim.crowd_demos` and the platform's own imitation code
(:mod:`robots.imitation.search`, :mod:`robots.imitation.goal_model`).

* ``seed000-fig5`` -- Experiment 1: for each of the eight classes, the model each condition
  picks -- L (local demonstrators' models, task difficulty d), C (the crowd's, d), CS (the
  crowd's, the satisfaction-combined score sd), CV (the crowd's, the visual-distance-combined
  score vd) -- scored by its difficulty d, its crowd satisfaction s (mean rating) and its
  visual distance v to the user's model; L and CV depend on which local participant is the
  user, so they are mean ± sd over the three.
* ``seed000-fig7`` -- Experiment 2: goal-model accuracy (class, each part, all four, a
  missing part) against training-set size, 10 random 80/20 splits, beside the ceiling the
  labels' noise allows.
* ``seed000-fig8`` -- Experiment 3: 11 simulated participants, each with their own model of
  each of the 8 classes, rate the d, sd and vd candidates 1..5 for "best representation"
  and "best imitation"; means ± sd and a one-way ANOVA per survey.

The paper prints no numbers for Fig. 5 and Fig. 8, only which condition comes out ahead:
those rows compare the orderings (``yes``/``no``) and give our values beside them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robots.imitation.evaluate import METRICS, learning_curves, plot_curves
from robots.imitation.features import extract_features
from robots.imitation.search import difficulty, normalised_visual_distance, rank
from robots.reproduce.base import Outcome, Progress, Row, pyplot
from robots.sim.crowd_demos import (
    CrowdConfig,
    RaterConfig,
    crowd_demonstrations,
    local_demonstrations,
    satisfaction,
    simulate_ratings,
)

#: The eight classes of Experiments 1 and 3 (seed 000 §V-B); Experiment 2 adds "tree".
EIGHT = ("car", "person", "house", "flower", "fish", "snake", "turtle", "chick")

ASSUMPTIONS = [
    "demonstrations and ratings come from robots.sim.crowd_demos (procedural shapes per "
    "class, worker habits, 10 % spam that keeps the HIT's class, raters with a taste "
    "model); its parameters are listed with their sources in that module",
    "100 build HITs per class (seed 000 §V-B); every answer is a candidate (no review)",
]


#: The harsher crowd: a quarter of the build HITs and of the raters spam, workers twice as
#: sloppy, raters noisier.
HARSH_BUILD = CrowdConfig(spam_share=0.25, sloppiness_max=4.0, n_spam_accounts=20)
HARSH_RATE = RaterConfig(spam_share=0.25, noise_sd=1.0)


def _configs(crowd: str) -> tuple[CrowdConfig | None, RaterConfig | None]:
    return (HARSH_BUILD, HARSH_RATE) if crowd == "harsh" else (None, None)


def _crowd(
    seed: int, n_per_class: int, classes: tuple[str, ...], crowd: str = "calibrated"
) -> tuple[Any, np.ndarray]:
    build, rate = _configs(crowd)
    demos = crowd_demonstrations(n_per_class, classes=classes, config=build, random_state=seed)
    ratings = simulate_ratings(demos, config=rate, random_state=seed + 1)
    sat = satisfaction(ratings, len(demos))
    return demos, np.where(np.isfinite(sat), sat, 1.0)


def fig5(
    *, seed: int, quick: bool, out_dir: Path, progress: Progress, crowd: str = "calibrated"
) -> Outcome:
    n = 30 if quick else 100
    classes = EIGHT[:4] if quick else EIGHT
    progress(f"fig5: {n} crowd demonstrations per class, ratings, 3 local demonstrators")
    demos, sat = _crowd(seed, n, classes, crowd)
    local = local_demonstrations(3, classes=classes, random_state=seed + 2)
    per: dict[str, dict[str, list[float]]] = {
        c: {"d": [], "s": [], "v": []} for c in ("L", "C", "CS", "CV")
    }
    table: dict[str, Any] = {}
    for cls in classes:
        rows = np.flatnonzero(demos.classes == cls)
        grids = demos.grids[rows]
        users = local.grids[local.classes == cls]
        d_all = difficulty(grids)
        picks: dict[str, list[tuple[float, float | None, float]]] = {k: [] for k in per}
        c_pick = int(rank(grids, "d").order[0])
        cs_pick = int(rank(grids, "sd", satisfaction=sat[rows]).order[0])
        for u, z in enumerate(users):
            others = np.delete(users, u, axis=0)
            lp = int(rank(others, "d").order[0])
            picks["L"].append(
                (
                    float(difficulty(others[lp : lp + 1])[0]),
                    None,
                    float(normalised_visual_distance(others[lp : lp + 1], z)[0]),
                )
            )
            cv_pick = int(rank(grids, "vd", z=z).order[0])
            v_all = normalised_visual_distance(grids, z)
            for name, pick in (("C", c_pick), ("CS", cs_pick), ("CV", cv_pick)):
                picks[name].append((float(d_all[pick]), float(sat[rows][pick]), float(v_all[pick])))
        table[cls] = {}
        for name, values in picks.items():
            d = [p[0] for p in values]
            s = [p[1] for p in values if p[1] is not None]
            v = [p[2] for p in values]
            table[cls][name] = {
                "d": [float(np.mean(d)), float(np.std(d))],
                "s": [float(np.mean(s)), float(np.std(s))] if s else None,
                "v": [float(np.mean(v)), float(np.std(v))],
            }
            per[name]["d"].append(float(np.mean(d)))
            if s:
                per[name]["s"].append(float(np.mean(s)))
            per[name]["v"].append(float(np.mean(v)))
    mean = {
        c: {k: (float(np.mean(v)) if v else None) for k, v in m.items()} for c, m in per.items()
    }

    def lowest(metric: str, among: tuple[str, ...]) -> str:
        return min(among, key=lambda c: mean[c][metric])  # type: ignore[return-value, arg-type]

    def highest(metric: str, among: tuple[str, ...]) -> str:
        return max(among, key=lambda c: mean[c][metric])  # type: ignore[return-value, arg-type]

    crowd = ("C", "CS", "CV")
    rows_out = [
        Row("C has the lowest difficulty d", True, lowest("d", ("L", *crowd)) == "C"),
        Row("C has the lowest satisfaction s", True, lowest("s", crowd) == "C"),
        Row("C is least similar (highest v)", True, highest("v", ("L", *crowd)) == "C"),
        Row("CS is liked better than C (s)", True, mean["CS"]["s"] > mean["C"]["s"]),  # type: ignore[operator]
        Row("CS is harder than C (d)", True, mean["CS"]["d"] > mean["C"]["d"]),  # type: ignore[operator]
        Row("crowd models easier than local (C d < L d)", True, mean["C"]["d"] < mean["L"]["d"]),  # type: ignore[operator]
    ]
    for c in ("L", "C", "CS", "CV"):
        for k in ("d", "s", "v"):
            value = mean[c][k]
            rows_out.append(Row(f"{c}: mean {k}", None, None if value is None else round(value, 3)))
    figure = out_dir / "seed000-fig5.png"
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), dpi=100)
    x = np.arange(len(classes))
    for k, (metric, label) in enumerate(
        (("d", "task difficulty d"), ("s", "crowd satisfaction s"), ("v", "visual distance v"))
    ):
        ax = axes[k]
        for j, c in enumerate(("L", "C", "CS", "CV")):
            vals = [table[cls][c][metric] for cls in classes]
            if any(v is None for v in vals):
                continue
            ax.bar(
                x + (j - 1.5) * 0.2,
                [v[0] for v in vals],
                0.2,
                yerr=[v[1] for v in vals],
                label=c,
                capsize=2,
                color=("tab:blue", "tab:orange", "tab:green", "tab:red")[j],
            )
        ax.set_xticks(x, classes, rotation=45, fontsize=8)
        ax.set_title(label, fontsize=9)
    axes[0].legend(fontsize=8)
    fig.suptitle("seed 000 Fig. 5, simulated crowd", fontsize=10)
    fig.tight_layout()
    fig.savefig(figure)
    plt.close(fig)
    return Outcome(
        "seed000-fig5",
        "Experiment 1: difficulty, satisfaction and visual distance per condition (seed 000 Fig. 5)",
        rows_out,
        data={"per_class": table, "mean": mean},
        files=[str(figure)],
        assumptions=ASSUMPTIONS
        + ["the user's model of each class is each of the three local demonstrators' in turn"],
    )


def fig7(
    *, seed: int, quick: bool, out_dir: Path, progress: Progress, crowd: str = "calibrated"
) -> Outcome:
    n_per_class = 30 if quick else 112  # 9 classes x 112 = 1008: 806 training at 80 %
    sizes = (25, 50, 100, 200) if quick else (25, 50, 100, 200, 400, 800)
    splits = 3 if quick else 10
    progress(f"fig7: {n_per_class} per class, sizes {sizes}, {splits} splits")
    demos = crowd_demonstrations(n_per_class, config=_configs(crowd)[0], random_state=seed)
    grids, classes, parts = demos.labelled()
    ceiling = demos.ceiling()
    curves = learning_curves(
        extract_features(grids), classes, parts, sizes, n_splits=splits, random_state=seed
    )
    used = [int(s) for s in curves["sizes"]]
    means = {m: np.nanmean(curves["scores"][m], axis=0) for m in METRICS}
    last, before = len(used) - 1, max(len(used) - 2, 0)
    rising = bool(means["all four"][last] - means["all four"][before] > 0.01)
    below = bool(means["all four"][last] < ceiling["all four"] - 0.02)
    rows = [
        Row("'all four' still maturing at the largest size", True, rising and below),
    ]
    for m in METRICS:
        rows.append(Row(f"{m} at {used[last]}", None, round(float(means[m][last]), 3)))
        rows.append(Row(f"{m}: ceiling of the labels' noise", None, round(ceiling[m], 3)))
    figure = plot_curves(
        curves,
        out_dir / "seed000-fig7.png",
        f"seed 000 Fig. 7, simulated crowd: {len(grids)} demonstrations, {splits} splits",
        ceiling,
    )
    return Outcome(
        "seed000-fig7",
        "Experiment 2: goal inference accuracy vs training-set size (seed 000 Fig. 7)",
        rows,
        data={
            "sizes": used,
            "mean": {m: means[m].tolist() for m in METRICS},
            "sd": {m: np.nanstd(curves["scores"][m], axis=0).tolist() for m in METRICS},
            "ceiling": ceiling,
        },
        files=[str(figure)],
        assumptions=ASSUMPTIONS,
    )


def _likert(latent: np.ndarray) -> np.ndarray:
    return 1 + np.searchsorted(np.array([-1.5, -0.5, 0.5, 1.5]), latent)


@dataclass
class StudyQuestion:
    """One survey page of Experiment 3: a participant, a class, a survey and the three
    candidates, with what the simulated participant answers."""

    participant: int
    class_name: str
    survey: str  # "representation" | "imitation"
    reference: list[int]  # the participant's own model
    candidates: dict[str, list[int]]  # method -> grid
    simulated: dict[str, int]  # method -> rating 1..5


#: ``collect(questions) -> [{method: rating}]``, one dict per question, in order: by default
#: the simulated participants' answers as they are; ``manage.py reproduce seed000-fig8
#: --platform`` posts them as compare HITs and reads the ratings back from the platform.
Collect = Callable[[list[StudyQuestion]], list[dict[str, int]]]


def _in_code(questions: list[StudyQuestion]) -> list[dict[str, int]]:
    return [dict(q.simulated) for q in questions]


def study_questions(seed: int, quick: bool, crowd: str = "calibrated") -> list[StudyQuestion]:
    """Experiment 3's survey pages with the simulated participants' answers."""
    n = 30 if quick else 100
    participants = 5 if quick else 11
    demos, sat = _crowd(seed, n, EIGHT, crowd)
    users = local_demonstrations(participants, classes=EIGHT, random_state=seed + 3)
    rng = np.random.default_rng(seed + 4)
    leniency = rng.normal(0.0, 0.5, participants)
    q = (demos.quality - demos.quality.mean()) / (demos.quality.std() or 1.0)
    out: list[StudyQuestion] = []
    for p in range(participants):
        for cls in EIGHT:
            rows = np.flatnonzero(demos.classes == cls)
            grids = demos.grids[rows]
            z = users.grids[(users.classes == cls)][p]
            picks = {
                "d": int(rank(grids, "d").order[0]),
                "sd": int(rank(grids, "sd", satisfaction=sat[rows]).order[0]),
                "vd": int(rank(grids, "vd", z=z).order[0]),
            }
            v = normalised_visual_distance(grids, z)
            answers: dict[str, dict[str, int]] = {"representation": {}, "imitation": {}}
            for method, pick in picks.items():
                rep = q[rows][pick] + leniency[p] + rng.normal(0.0, 0.8)
                imi = 1.5 - 4.0 * v[pick] + 0.3 * q[rows][pick] + leniency[p] + rng.normal(0.0, 0.8)
                answers["representation"][method] = int(_likert(np.array([rep]))[0])
                answers["imitation"][method] = int(_likert(np.array([imi]))[0])
            candidates = {m: [int(c) for c in grids[i]] for m, i in picks.items()}
            for survey in ("representation", "imitation"):
                out.append(
                    StudyQuestion(p, cls, survey, [int(c) for c in z], candidates, answers[survey])
                )
    return out


def fig8(
    *,
    seed: int,
    quick: bool,
    out_dir: Path,
    progress: Progress,
    crowd: str = "calibrated",
    collect: Collect | None = None,
) -> Outcome:
    from scipy.stats import f_oneway

    questions = study_questions(seed, quick, crowd)
    participants = len({q.participant for q in questions})
    progress(f"fig8: {participants} participants x {len(EIGHT)} models, d / sd / vd candidates")
    answered = (collect or _in_code)(questions)
    ratings: dict[str, dict[str, list[int]]] = {
        s: {m: [] for m in ("d", "sd", "vd")} for s in ("representation", "imitation")
    }
    for question, answer in zip(questions, answered, strict=True):
        for method, value in answer.items():
            ratings[question.survey][method].append(int(value))
    summary: dict[str, Any] = {}
    rows_out = []
    for survey, by_method in ratings.items():
        means = {m: float(np.mean(v)) for m, v in by_method.items()}
        sds = {m: float(np.std(v)) for m, v in by_method.items()}
        p_value = float(f_oneway(*by_method.values()).pvalue)
        summary[survey] = {"mean": means, "sd": sds, "anova_p": p_value}
        best = max(means, key=lambda m: means[m])
        worst = min(means, key=lambda m: means[m])
        expected_best = "sd" if survey == "representation" else "vd"
        rows_out.append(Row(f"{survey}: best method", expected_best, best))
        rows_out.append(Row(f"{survey}: d rated lowest", True, worst == "d"))
        rows_out.append(Row(f"{survey}: difference significant (p < 0.05)", False, p_value < 0.05))
        for m in ("d", "sd", "vd"):
            rows_out.append(Row(f"{survey}: {m} mean rating", None, round(means[m], 2)))
    figure = out_dir / "seed000-fig8.png"
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=110)
    x = np.arange(2)
    for j, m in enumerate(("d", "sd", "vd")):
        ax.bar(
            x + (j - 1) * 0.25,
            [summary[s]["mean"][m] for s in ratings],
            0.25,
            yerr=[summary[s]["sd"][m] for s in ratings],
            label=m,
            capsize=3,
            color=("0.75", "0.45", "0.15")[j],
        )
    ax.set_xticks(x, ["Best Representation", "Best Imitation"])
    ax.set_ylim(0, 5.5)
    ax.set_ylabel("rating 1..5 (mean ± sd)")
    ax.set_title(f"seed 000 Fig. 8, {participants} simulated participants x 8 models", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(figure)
    plt.close(fig)
    return Outcome(
        "seed000-fig8",
        "Experiment 3: users' ratings of the d, sd and vd candidates (seed 000 Fig. 8)",
        rows_out,
        files=[str(figure)],
        data={**summary, "answered_on": "platform" if collect else "in code"},
        assumptions=ASSUMPTIONS
        + [
            "participants know their own model's class (the study's goal inference is "
            "taken as right)",
            "a participant's 'representation' rating follows the candidate's latent quality, "
            "their 'imitation' rating its visual distance to their own model (and a little "
            "quality), each with leniency and noise; the ANOVA is one-way per survey, the "
            "paper's three-way",
        ],
    )
