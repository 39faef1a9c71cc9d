"""Grading: grade-set design, mean grades with intervals, Bradley–Terry, winners."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from scipy import stats

from crowdplatform.quality.grading import (
    BradleyTerry,
    GradeDesignError,
    ItemGrade,
    best_per_group,
    design_grade_sets,
    grade_summary,
    grade_verdict,
    needs_adjudication,
    pairwise_wins,
    trivial_grading,
)


def _graded(quality: dict, sets: list[list], rng: np.random.Generator, noise: float = 1.0):
    """Each set graded by a worker: the item's quality plus noise, rounded, on 1..10."""
    return [
        {item: float(np.clip(np.rint(quality[item] + rng.normal(0, noise)), 1, 10)) for item in s}
        for s in sets
    ]


# ---------------------------------------------------------------------------- design


@pytest.mark.parametrize(
    ("n", "k", "r"),
    [(16, 4, 3), (6, 4, 2), (10, 5, 3), (7, 4, 4), (9, 6, 2), (4, 4, 3), (50, 10, 3)],
)
def test_every_item_is_shown_r_times_and_never_twice_in_a_set(n: int, k: int, r: int) -> None:
    items = [f"model-{i}" for i in range(n)]
    for seed in range(5):
        sets = design_grade_sets(items, k, r, random_state=seed)
        assert len(sets) == n * r // k
        assert all(len(s) == k and len(set(s)) == k for s in sets)
        shown = Counter(item for s in sets for item in s)
        assert shown == dict.fromkeys(items, r)


def test_design_is_seeded_and_shuffled() -> None:
    items = list(range(16))
    a = design_grade_sets(items, random_state=1)
    assert a == design_grade_sets(items, random_state=1)
    assert a != design_grade_sets(items, random_state=2)
    # Rounds are shuffled independently: items meet different partners across rounds.
    partners = {i: set() for i in items}
    for s in a:
        for i in s:
            partners[i] |= set(s) - {i}
    assert np.mean([len(p) for p in partners.values()]) > 6  # 3 rounds x 3 partners, few repeats


def test_impossible_designs_say_why() -> None:
    with pytest.raises(GradeDesignError, match="not a multiple of the set size 4"):
        design_grade_sets(range(7), 4, 3)
    with pytest.raises(GradeDesignError, match="cannot fill a set of 5"):
        design_grade_sets(range(4), 5, 5)
    with pytest.raises(GradeDesignError, match="between 4 and 10"):
        design_grade_sets(range(30), 3, 3)
    with pytest.raises(GradeDesignError, match="between 4 and 10"):
        design_grade_sets(range(30), 11, 11)
    with pytest.raises(GradeDesignError, match="distinct"):
        design_grade_sets([1, 1, 2, 3], 4, 1)
    with pytest.raises(GradeDesignError, match="at least once"):
        design_grade_sets(range(8), 4, 0)
    assert isinstance(GradeDesignError("x"), ValueError)


# ------------------------------------------------------------------------ aggregation


def test_mean_interval_and_spread_by_hand() -> None:
    answers = [{"a": 6, "b": 2}, {"a": 8, "b": 2}, {"a": 7, "c": 9}]
    summary = grade_summary(answers)
    a = summary["a"]
    assert (a.n, a.mean, a.std, a.spread) == (3, 7.0, 1.0, 2.0)
    half = stats.t.ppf(0.975, 2) * 1.0 / math.sqrt(3)  # 2.4841
    assert (a.low, a.high) == pytest.approx((7 - half, 7 + half))
    assert summary["b"].low == summary["b"].high == 2.0  # two equal grades: no spread
    assert (summary["c"].low, summary["c"].high) == (1.0, 10.0)  # one grade says little
    assert list(summary) == ["a", "b", "c"]
    wide = grade_summary([{"x": 1}, {"x": 10}])["x"]
    assert (wide.low, wide.high) == (1.0, 10.0)  # clipped to the scale
    wilson = grade_summary(answers, method="wilson")["a"]
    assert 1.0 <= wilson.low < 7.0 < wilson.high <= 10.0
    with pytest.raises(ValueError, match="outside"):
        grade_summary([{"a": 11}])
    with pytest.raises(ValueError):
        grade_summary(answers, method="bayes")  # type: ignore[arg-type]


def test_t_interval_covers_the_true_mean_about_as_often_as_promised() -> None:
    rng = np.random.default_rng(0)
    hits = 0
    trials = 400
    for _ in range(trials):
        grades = rng.normal(5.5, 1.2, 6)
        g = grade_summary([{"x": float(v)} for v in np.clip(grades, 1, 10)])["x"]
        hits += g.low <= 5.5 <= g.high
    assert 0.9 < hits / trials < 0.99


def test_pairwise_wins_by_hand() -> None:
    items, winner, loser, weight = pairwise_wins([{"a": 9, "b": 5, "c": 5}])
    assert items == ["a", "b", "c"]
    pairs = sorted(
        (items[w], items[b], float(x)) for w, b, x in zip(winner, loser, weight, strict=True)
    )
    assert pairs == [("a", "b", 1.0), ("a", "c", 1.0), ("b", "c", 0.5), ("c", "b", 0.5)]


def test_bradley_terry_agrees_with_the_mean_on_a_clear_case() -> None:
    rng = np.random.default_rng(4)
    quality = {f"m{i}": q for i, q in enumerate(np.linspace(2.0, 9.0, 16))}
    sets = design_grade_sets(list(quality), 4, 3, random_state=4)
    answers = _graded(quality, sets, rng, noise=0.5)
    means = {item: g.mean for item, g in grade_summary(answers).items()}
    bt = BradleyTerry().fit(answers).scores()
    rho = stats.spearmanr([means[i] for i in quality], [bt[i] for i in quality]).statistic
    assert rho > 0.95
    assert max(bt, key=bt.get) == max(means, key=means.get) == "m15"
    assert min(bt, key=bt.get) == "m0"


def test_bradley_terry_mm_reaches_the_maximum_likelihood() -> None:
    """Against direct numerical maximisation of the same (prior-regularised) likelihood."""
    from scipy.optimize import minimize

    rng = np.random.default_rng(2)
    quality = {i: float(q) for i, q in enumerate(rng.uniform(2, 9, 8))}
    sets = design_grade_sets(list(quality), 4, 4, random_state=2)
    answers = _graded(quality, sets, rng, noise=1.5)
    items, winner, loser, weight = pairwise_wins(answers)
    prior = 0.5

    def nll(s: np.ndarray) -> float:
        pair = weight * np.logaddexp(0, s[loser] - s[winner])
        ref = prior * (np.logaddexp(0, -s) + np.logaddexp(0, s))  # one win, one loss vs 0
        return float(pair.sum() + ref.sum())

    direct = minimize(nll, np.zeros(len(items)), method="BFGS", options={"gtol": 1e-10}).x
    model = BradleyTerry(prior=prior, tol=1e-12, max_iter=20000).fit(answers)
    assert model.items_ == items
    assert model.strength_ == pytest.approx(direct, abs=1e-4)


def test_bradley_terry_stays_finite_for_an_item_that_always_wins() -> None:
    answers = [{"a": 10, "b": 3, "c": 4, "d": 2}, {"a": 9, "b": 5, "c": 3, "d": 4}]
    model = BradleyTerry().fit(answers)
    s = model.scores()
    assert all(math.isfinite(v) for v in s.values())
    assert max(s, key=s.get) == "a"
    with pytest.raises(ValueError, match="chain of wins"):
        BradleyTerry(prior=0).fit(answers)  # nothing ever beat "a": its strength is infinite
    # Without a prior it works when everyone won and lost something.
    loop = [{"a": 9, "b": 5, "c": 3, "d": 1}, {"d": 9, "c": 5, "b": 3, "a": 1}]
    flat = BradleyTerry(prior=0).fit(loop).strength_
    assert flat == pytest.approx(np.zeros(4), abs=1e-6)


def test_best_per_group_and_unusable_under_six() -> None:
    summary = {
        "mug-a": ItemGrade(3, 7.3, 0.5, 1.0, 6.0, 8.0),
        "mug-b": ItemGrade(3, 5.0, 0.5, 1.0, 4.0, 6.0),
        "can-a": ItemGrade(3, 5.9, 1.0, 2.0, 3.5, 8.0),
        "can-b": ItemGrade(3, 4.0, 1.0, 2.0, 2.0, 6.0),
        "box-a": ItemGrade(3, 6.0, 1.0, 2.0, 3.5, 8.0),
    }
    groups = {"mug-a": "mug", "mug-b": "mug", "can-a": "can", "can-b": "can", "box-a": "box"}
    result = best_per_group(summary, groups)
    assert (result["mug"].item, result["mug"].unusable) == ("mug-a", False)
    assert (result["can"].item, result["can"].score, result["can"].unusable) == ("can-a", 5.9, True)
    assert result["box"].unusable is False  # exactly 6 is usable
    stricter = best_per_group({k: v.mean for k, v in summary.items()}, groups, threshold=7.5)
    assert all(w.unusable for w in stricter.values())


def test_end_to_end_campaign_finds_the_winners_and_the_unusable_object() -> None:
    """16 candidate models each for 2 objects; one object's models are all poor."""
    rng = np.random.default_rng(6)
    quality, groups = {}, {}
    for obj, top in (("milk", 9.0), ("sprite", 4.5)):
        for i, q in enumerate(np.linspace(2.0, top, 16)):
            quality[f"{obj}-{i}"] = q
            groups[f"{obj}-{i}"] = obj
    answers = []
    for obj in ("milk", "sprite"):
        mine = [m for m in quality if groups[m] == obj]
        answers += _graded(quality, design_grade_sets(mine, 4, 3, random_state=6), rng, 0.7)
    winners = best_per_group(grade_summary(answers), groups)
    assert winners["milk"].item in {"milk-15", "milk-14"} and not winners["milk"].unusable
    assert winners["sprite"].unusable


def test_supervisor_queue_verdicts_and_trivial_work() -> None:
    summary = grade_summary(
        [{"a": 2, "b": 5, "c": 5}, {"a": 9, "b": 6, "c": 5}, {"a": 5, "b": 5, "c": 5}]
    )
    assert needs_adjudication(summary, max_spread=2) == ["a"]
    assert needs_adjudication(summary, max_spread=0) == ["a", "b"]
    assert grade_verdict(summary["b"]) == "undecided"
    assert grade_verdict(8.0) == "approve" and grade_verdict(3.5) == "reject"
    assert grade_verdict(6.0) == "approve"  # at the threshold
    with pytest.raises(ValueError):
        grade_verdict(5.0, approve_at=4, reject_below=6)
    assert "same grade" in (trivial_grading({"a": 5, "b": 5, "c": 5, "d": 5}) or "")
    assert trivial_grading({"a": 5, "b": 6, "c": 5, "d": 5}) is None
    assert trivial_grading([7]) is None
