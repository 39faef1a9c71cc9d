"""PURE: seed 001's experiments (§4.1-4.4, §5.1-5.3) with the simulated players of
:mod:`robots.reproduce.play` and the platform's own model and statistics
(:mod:`crowdplatform.labels.matching_rate`, :mod:`crowdplatform.quality.wilson`).

* ``seed001-cm``      -- six test cases (groups of 5, 10 and 15 object types x 2 and 5
  validation images, 25 players, 10 minutes each); ``c_m`` estimated per case as the paper
  did, their mean and sd beside 0.0241 / 0.00408 s⁻¹; Fig. 5B's share of validation
  labels classified (>= 5 matches, > 70 % confidence, right); Table 1's Wilson interval.
* ``seed001-glove``   -- 3 stiffness classes, 3 objects (cheese, tomato, pepper grinder):
  total matches in 10 minutes (375 in the paper), per-object confidence and Wilson
  interval, the matching-rate model's prediction beside the simulated curve (Fig. 8A).
* ``seed001-bottles`` -- 5 object types, 4 of them in one super-category, 3 objects (a big
  and a small bottle, a chips can): total matches (87), time until the bottles have their
  3 matches (96 s), the bottles' pooled confidence and interval (57 of 63 -> 80.7-95.6 %),
  the model's prediction (Fig. 8B).
"""

from __future__ import annotations

from pathlib import Path

from crowdplatform.labels.matching_rate import (
    PAPER_CM,
    PAPER_CM_SD,
    estimate_cm,
    expected_matches,
)
from crowdplatform.quality.wilson import wilson_interval
from robots.reproduce.base import Outcome, Progress, Row, mean_sd, pyplot
from robots.reproduce.play import PlayConfig, PlayResult, Request, simulate

#: COCO 2017 object types with their COCO super-categories (the paper drew its object-type
#: classes from COCO's 2017 training set, §4.1).
COCO_TYPES: dict[str, str] = {
    "bicycle": "vehicle",
    "car": "vehicle",
    "bus": "vehicle",
    "bird": "animal",
    "cat": "animal",
    "dog": "animal",
    "bottle": "kitchen",
    "cup": "kitchen",
    "bowl": "kitchen",
    "banana": "food",
    "apple": "food",
    "pizza": "food",
    "chair": "furniture",
    "laptop": "electronic",
    "clock": "indoor",
}

ASSUMPTIONS = [
    "players: simulated (robots.reproduce.play): each action takes a lognormal time with "
    "mean 4 s; a player takes a chain that matches an unknown tile with probability 0.115 "
    "when one is on the board -- the one parameter calibrated, on seed001-glove's 375 matches",
    "honest players answer right with probability 0.92 (0.8 when another attribute of the "
    "game shares the picture's super-category, and then pass on the tile with probability "
    "0.3 per such attribute)",
    "a session starts past the training levels and ends after a cleared level with "
    "probability 0.35 or when the game is lost",
]


#: The harsher crowd: players right 75 % of the time (60 % beside a confusable attribute),
#: passing on confusable tiles half the time.
HARSH = {"accuracy": 0.75, "accuracy_confusable": 0.6, "hesitation": 0.5}


def _people(crowd: str) -> dict[str, float]:
    return dict(HARSH) if crowd == "harsh" else {}


def _share(counts: dict[str, int], truth: str) -> tuple[int, int]:
    return counts.get(truth, 0), sum(counts.values())


def _curve_plot(result: PlayResult, predicted_per_label: float, title: str, path: Path) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=110)
    times, means = result.cumulative(step=10.0)
    ax.plot(times, means, label="simulated players (mean per request)")
    ax.plot(
        [0, result.config.seconds],
        [0, predicted_per_label],
        linestyle="--",
        label=f"eq. 1, c_m = {PAPER_CM}",
    )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("matches per request")
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _seconds(quick: bool) -> float:
    return 150.0 if quick else 600.0


def glove(
    *, seed: int, quick: bool, out_dir: Path, progress: Progress, crowd: str = "calibrated"
) -> Outcome:
    seconds = _seconds(quick)
    requests = [Request("cheese", "medium"), Request("tomato", "soft"), Request("pepper", "hard")]
    cfg = PlayConfig(
        attributes=["soft", "medium", "hard"],
        requests=requests,
        seconds=seconds,
        **_people(crowd),
    )
    progress("glove: 25 players, 3 stiffness classes")
    result = simulate(cfg, seed=seed)
    scale = seconds / 600.0
    predicted = expected_matches(PAPER_CM, cfg.players, len(requests), cfg.a_g, cfg.a_t, seconds)
    rows = [
        Row(
            "total matches (10 min)" if not quick else "total matches (2.5 min)",
            round(375 * scale),
            result.total_matches(),
            note="the calibration target",
        ),
        Row("eq. 1 prediction, total", None, round(predicted * len(requests), 1)),
    ]
    lows, highs, per_object = [], [], {}
    for r in requests:
        k, n = _share(result.counts(r.key), r.truth)
        lo, hi = wilson_interval(k, n)
        lows.append(lo)
        highs.append(hi)
        per_object[r.key] = {"right": k, "matches": n, "wilson": [lo, hi]}
        rows.append(Row(f"{r.key} confidence", None, round(100 * k / n, 1) if n else None, "%"))
    mean_lo, _ = mean_sd(lows)
    mean_hi, _ = mean_sd(highs)
    rows.append(Row("mean interval, lower", 82.1, round(100 * mean_lo, 1), "%"))
    rows.append(Row("mean interval, upper", 89.1, round(100 * mean_hi, 1), "%"))
    figure = out_dir / "seed001-glove.png"
    _curve_plot(result, predicted, "seed 001 glove: matches per object", figure)
    return Outcome(
        "seed001-glove",
        "exoskeleton glove, stiffness of 3 objects (seed 001 §5.2, Fig. 7-8A)",
        rows,
        data={"objects": per_object, "curve": result.cumulative(10.0), "actions": result.actions},
        files=[str(figure)],
        assumptions=ASSUMPTIONS,
    )


def bottles(
    *, seed: int, quick: bool, out_dir: Path, progress: Progress, crowd: str = "calibrated"
) -> Outcome:
    seconds = _seconds(quick)
    types = ["bottle", "cup", "bowl", "wine glass", "can"]
    sup = {"bottle": "kitchen", "cup": "kitchen", "bowl": "kitchen", "wine glass": "kitchen"}
    requests = [
        Request("big bottle", "bottle"),
        Request("small bottle", "bottle"),
        Request("chips can", "can"),
    ]
    cfg = PlayConfig(
        attributes=types,
        supercategories=sup,
        requests=requests,
        seconds=seconds,
        **_people(crowd),
    )
    progress("bottles: 25 players, 5 object types, 4 in one super-category")
    result = simulate(cfg, seed=seed)
    scale = seconds / 600.0
    predicted = expected_matches(
        PAPER_CM, cfg.players, len(requests), cfg.a_g, cfg.a_t, seconds, cfg.sizes
    )
    three = [result.time_to(k, 3) for k in ("big bottle", "small bottle")]
    ready = None if None in three else max(t for t in three if t is not None)
    k = n = 0
    for key in ("big bottle", "small bottle"):
        a, b = _share(result.counts(key), "bottle")
        k, n = k + a, n + b
    lo, hi = wilson_interval(k, n) if n else (None, None)
    can_k, can_n = _share(result.counts("chips can"), "can")
    rows = [
        Row("total matches", round(87 * scale), result.total_matches()),
        Row("eq. 1 prediction, total", None, round(predicted * len(requests), 1)),
        Row("bottles have 3 matches after", 96.0, ready, " s"),
        Row("bottle confidence", 90.6, round(100 * k / n, 1) if n else None, "%"),
        Row("bottle interval, lower", 80.7, None if lo is None else round(100 * lo, 1), "%"),
        Row("bottle interval, upper", 95.6, None if hi is None else round(100 * hi, 1), "%"),
        Row("can confidence", 50.0, round(100 * can_k / can_n, 1) if can_n else None, "%"),
    ]
    figure = out_dir / "seed001-bottles.png"
    _curve_plot(result, predicted, "seed 001 bottles: matches per object", figure)
    return Outcome(
        "seed001-bottles",
        "bottle sorting, 3 objects re-evaluated by the players (seed 001 §5.3, Table 1, Fig. 8B)",
        rows,
        data={
            "matches": {key: len(v) for key, v in result.matches.items()},
            "curve": result.cumulative(10.0),
        },
        files=[str(figure)],
        assumptions=ASSUMPTIONS,
    )


def matching_constant(
    *, seed: int, quick: bool, out_dir: Path, progress: Progress, crowd: str = "calibrated"
) -> Outcome:
    seconds = _seconds(quick)
    names = list(COCO_TYPES)
    cases = []
    estimates = []
    for case, (a_t, n_requests) in enumerate([(5, 2), (5, 5), (10, 2), (10, 5), (15, 2), (15, 5)]):
        progress(f"c_m: {a_t} object types, {n_requests} validation images")
        # the first a_t types: 5 -> five super-categories, 10 and 15 -> repeats
        attributes = [names[(i * 3) % 15] for i in range(5)] if a_t == 5 else names[:a_t]
        if a_t == 10:
            attributes = names[:9] + ["chair"]
        sup = {a: COCO_TYPES[a] for a in attributes}
        truths = [attributes[(seed + case + i) % a_t] for i in range(n_requests)]
        requests = [Request(f"validation {i + 1}", t) for i, t in enumerate(truths)]
        cfg = PlayConfig(
            attributes=attributes,
            supercategories=sup,
            requests=requests,
            seconds=seconds,
            **_people(crowd),
        )
        result = simulate(cfg, seed=seed * 1000 + case)
        estimate = estimate_cm(result.windows)
        c_m = estimate.c_m if estimate else 0.0
        estimates.append(c_m)
        classified = 0
        for r in requests:
            counts = result.counts(r.key)
            right, total = _share(counts, r.truth)
            top = max(counts, key=lambda a: counts[a]) if counts else None
            if total >= 5 and right / total > 0.7 and top == r.truth:
                classified += 1
        cases.append(
            {
                "a_t": a_t,
                "validation_images": n_requests,
                "c_m": c_m,
                "matches": result.total_matches(),
                "classified": classified,
                "curve": result.cumulative(30.0),
            }
        )
    mean, sd = mean_sd(estimates)
    small = [c for c in cases if c["a_t"] in (5, 10)]
    all_small = sum(c["classified"] for c in small) == sum(c["validation_images"] for c in small)
    big = [c for c in cases if c["a_t"] == 15]
    big_share = sum(c["classified"] for c in big) / sum(c["validation_images"] for c in big)
    lo, hi = wilson_interval(57, 63)
    rows = [
        Row("c_m, mean over the 6 cases", PAPER_CM, round(mean, 4), " 1/s"),
        Row("c_m, sd over the cases", PAPER_CM_SD, round(sd, 5), " 1/s"),
        Row("every label classified with 5 or 10 types", True, all_small),
        Row("share classified with 15 types", "lower", round(100 * big_share, 1), "%"),
        Row("Wilson 57 of 63, lower", 80.7, round(100 * lo, 1), "%", "the platform's formula"),
        Row("Wilson 57 of 63, upper", 95.6, round(100 * hi, 1), "%", "the platform's formula"),
    ]
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=110)
    for c in cases:
        t, m = c["curve"]
        ax.plot(t, m, label=f"{c['a_t']} types, {c['validation_images']} images")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("matches per validation image")
    ax.set_title(f"seed 001 Fig. 5A, simulated: c_m = {mean:.4f} (paper {PAPER_CM})")
    ax.legend(fontsize=7)
    fig.tight_layout()
    figure = out_dir / "seed001-cm.png"
    fig.savefig(figure)
    plt.close(fig)
    return Outcome(
        "seed001-cm",
        "matching constant c_m from play, and Table 1's Wilson interval (seed 001 §5.1)",
        rows,
        data={"cases": cases},
        files=[str(figure)],
        assumptions=ASSUMPTIONS,
    )
