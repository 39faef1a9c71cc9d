"""Dynamic overlap and weighted request scheduling."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from crowdplatform.quality.overlap import (
    categorical_overlap,
    effective_labels,
    inclusion_probabilities,
    ratings_overlap,
    request_weights,
    sample_requests,
)

# --- dynamic overlap --------------------------------------------------------------------


def test_categorical_task_gets_answers_until_its_posterior_reaches_the_target() -> None:
    assert categorical_overlap([0.6, 0.4], 2).more
    confident = categorical_overlap([0.97, 0.03], 2)
    assert not confident.more and confident.reason == "confident"
    at_target = categorical_overlap([0.95, 0.05], 3, target=0.95)
    assert not at_target.more
    capped = categorical_overlap([0.6, 0.4], 5, max_assignments=5)
    assert not capped.more and capped.review
    assert categorical_overlap([1.0, 0.0], 0, min_answers=1).reason == "too_few"


def test_categorical_overlap_spends_answers_where_they_are_needed() -> None:
    # simulated: easy tasks (workers 95 % right) stop early, hard ones (65 %) get more
    rng = np.random.default_rng(3)

    def answers_used(accuracy: float) -> float:
        used = []
        for _ in range(300):
            votes = np.zeros(2)
            n = 0
            while True:
                # posterior under a one-coin model with the known accuracy
                log_odds = (votes[0] - votes[1]) * math.log(accuracy / (1 - accuracy))
                p0 = 1 / (1 + math.exp(-log_odds))
                if not categorical_overlap([p0, 1 - p0], n, target=0.95, max_assignments=9).more:
                    break
                votes[0 if rng.random() < accuracy else 1] += 1
                n += 1
            used.append(n)
        return float(np.mean(used))

    easy, hard = answers_used(0.95), answers_used(0.65)
    assert easy < 2.5 < 5 < hard <= 9


def test_ratings_get_answers_until_the_interval_is_narrow() -> None:
    agreeing = [[4, 2, 5], [4, 2, 5], [4, 3, 5]]
    wide = [[1, 3], [5, 3], [2, 3]]
    d = ratings_overlap(agreeing, max_width=3.0)
    assert not d.more and d.reason == "confident"
    more = ratings_overlap(wide, max_width=3.0, max_assignments=10)
    assert more.more and more.extra >= 1 and more.confidence > 3.0
    # the promised number of extra answers is enough at the current spread
    sd = float(np.std(np.asarray(wide, dtype=float), axis=0, ddof=1).max())
    n = len(wide) + more.extra
    from scipy import stats

    assert 2 * stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n) <= 3.0
    assert ratings_overlap(wide, max_width=3.0, max_assignments=3).review
    assert ratings_overlap([[3, 3]], max_width=3.0).reason == "too_few"


def test_identical_ratings_are_not_certain_below_the_sd_floor() -> None:
    same = [[3], [3]]
    assert ratings_overlap(same, max_width=1.0).more  # floor 0.5: width 9 at n = 2
    assert not ratings_overlap(same, max_width=1.0, min_sd=0.0).more


# --- weighted scheduling ---------------------------------------------------------------


def test_requests_are_weighted_by_need_age_and_hint_fit() -> None:
    w = request_weights([5, 1, 0, 5], age_seconds=[0, 0, 0, 600], fit=[1, 1, 1, 0])
    assert w[2] == 0.0  # needs nothing: never drawn
    assert w[0] > w[1]  # shorter of matches: more need
    assert w[3] == pytest.approx(w[0] * 2 / 2)  # older by age_scale but no hint fit
    with pytest.raises(ValueError):
        request_weights([1], fit=[2])


def test_the_top_k_is_not_the_same_for_everyone() -> None:
    weights = request_weights([9, 9, 1, 1, 1, 1, 1, 1, 1, 1])
    draws = [tuple(sorted(sample_requests(weights, 2, seed))) for seed in range(50)]
    assert len(set(draws)) > 10  # different players see different requests
    seen = {i for d in draws for i in d}
    assert seen == set(range(10))  # nobody waits forever
    # a fixed order would give everyone the same two
    assert sample_requests(weights, 2, 1).tolist() != sample_requests(weights, 2, 2).tolist()
    assert sample_requests(weights, 2, 7).tolist() == sample_requests(weights, 2, 7).tolist()


def test_sampling_is_without_replacement_and_skips_zero_weights() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        got = sample_requests([3.0, 0.0, 1.0, 2.0], 3, rng)
        assert sorted(got.tolist()) == [0, 2, 3]
    assert sample_requests([0.0, 1.0], 2, rng).tolist() == [1]
    assert sample_requests([], 2, rng).size == 0


def _exact_inclusion(w: list[float], k: int) -> np.ndarray:
    """Successive sampling by enumerating every ordered draw (small cases)."""
    out = np.zeros(len(w))
    for draw in itertools.permutations(range(len(w)), k):
        p, left = 1.0, sum(w)
        for j in draw:
            p *= w[j] / left
            left -= w[j]
        out[list(draw)] += p
    return out


@pytest.mark.parametrize("k", [1, 2, 3])
def test_inclusion_probabilities_are_exact(k: int) -> None:
    w = [1.0, 2.0, 3.0, 10.0, 0.5, 0.01, 7.0]
    assert inclusion_probabilities(w, k) == pytest.approx(_exact_inclusion(w, k), abs=1e-9)
    assert inclusion_probabilities(w, k).sum() == pytest.approx(k)


def test_inclusion_probabilities_match_simulation() -> None:
    weights = request_weights([8, 3, 3, 1, 1, 6], age_seconds=[0, 900, 0, 0, 3000, 60])
    k, draws = 2, 20_000
    rng = np.random.default_rng(11)
    counts = np.zeros(weights.size)
    for _ in range(draws):
        counts[sample_requests(weights, k, rng)] += 1
    expected = inclusion_probabilities(weights, k)
    se = np.sqrt(expected * (1 - expected) / draws)
    assert np.all(np.abs(counts / draws - expected) < 4 * se + 1e-9)
    # and not the uniform k / l the old ETA assumed
    assert np.abs(expected - k / weights.size).max() > 0.1


def test_effective_labels_turn_the_eta_into_the_schedulers_assumption() -> None:
    equal = inclusion_probabilities([2.0] * 8, 2)
    assert effective_labels(equal, 2) == pytest.approx([8.0] * 8)  # the uniform 1/l
    pi = inclusion_probabilities([1.0, 1.0, 8.0, 0.0], 2)
    eff = effective_labels(pi, 2)
    assert eff[2] < 3 < eff[0] and math.isinf(eff[3])
    assert inclusion_probabilities([1.0, 3.0], 5).tolist() == [1.0, 1.0]
