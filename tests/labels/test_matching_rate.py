"""Matching-rate model (seed 001 eq. 1-5): generating function, difficulty, c_m, ETA."""

from __future__ import annotations

import itertools
import math
import random
from collections import Counter
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from crowdplatform.labels.matching_rate import (
    PAPER_A_G,
    PAPER_CM,
    PAPER_CM_SD,
    Window,
    difficulty,
    estimate_cm,
    eta_seconds,
    expected_match_rate,
    expected_matches,
    expected_supercategories,
    supercategory_distribution,
    supercategory_sizes,
)


def brute_force(sizes: list[int], a_g: int) -> list[Fraction]:
    """P(s_g = i) by enumerating every one of the C(a_t, a_g) attribute samples."""
    attribute_category = [c for c, size in enumerate(sizes) for _ in range(size)]
    counts = Counter(
        len({attribute_category[a] for a in sample})
        for sample in itertools.combinations(range(len(attribute_category)), a_g)
    )
    total = math.comb(len(attribute_category), a_g)
    return [Fraction(counts.get(i, 0), total) for i in range(a_g + 1)]


def random_grouping(rng: random.Random, a_t: int) -> list[int]:
    """Attributes 0..a_t-1 thrown into a random number of super-categories."""
    n_groups = rng.randint(1, a_t)
    labels = [rng.randrange(n_groups) for _ in range(a_t)]
    return list(Counter(labels).values())


@pytest.mark.parametrize("seed", range(8))
def test_generating_function_equals_brute_force_enumeration(seed: int) -> None:
    rng = random.Random(seed)
    sizes = random_grouping(rng, rng.randint(1, 10))
    for a_g in range(sum(sizes) + 1):
        exact = brute_force(sizes, a_g)
        assert supercategory_distribution(sizes, a_g) == exact
        assert expected_supercategories(sizes, a_g) == sum(i * p for i, p in enumerate(exact))


@given(
    sizes=st.lists(st.integers(1, 4), min_size=1, max_size=5).filter(lambda s: sum(s) <= 11),
    data=st.data(),
)
def test_generating_function_equals_brute_force_property(
    sizes: list[int], data: st.DataObject
) -> None:
    a_g = data.draw(st.integers(0, sum(sizes)))
    dist = supercategory_distribution(sizes, a_g)
    assert dist == brute_force(sizes, a_g)
    assert sum(dist) == 1
    assert all(isinstance(p, Fraction) and p >= 0 for p in dist)


def test_distribution_on_a_large_group_sums_to_one_and_matches_linearity() -> None:
    # 80 attributes in 12 super-categories (COCO-like); E[s_g] by linearity of
    # expectation: sum over super-categories of P(at least one of it is sampled).
    sizes = [1, 8, 5, 6, 10, 5, 7, 10, 10, 6, 5, 7]
    a_t = sum(sizes)
    for a_g in (1, 5, 10, 30):
        dist = supercategory_distribution(sizes, a_g)
        assert len(dist) == a_g + 1 and sum(dist) == 1
        hit = sum(1 - Fraction(math.comb(a_t - s, a_g), math.comb(a_t, a_g)) for s in sizes)
        assert expected_supercategories(sizes, a_g) == hit


def test_hand_computed_small_case() -> None:
    # cutlery {fork, knife, spoon} + orange + tv, 2 sampled: C(5,2) = 10 samples, of
    # which C(3,2) = 3 stay inside cutlery -> P(1) = 3/10, P(2) = 7/10, E = 17/10.
    assert supercategory_distribution([3, 1, 1], 2) == [0, Fraction(3, 10), Fraction(7, 10)]
    assert expected_supercategories([3, 1, 1], 2) == Fraction(17, 10)
    assert difficulty([3, 1, 1], 2) == Fraction(20, 17)


def test_difficulty_bounds() -> None:
    assert difficulty([1] * 10, 5) == 1  # every attribute its own super-category
    assert difficulty([7], 5) == 5  # all in one super-category
    # the paper's bottle sorting: 4 of 5 object types in one super-category
    assert expected_supercategories([4, 1], 5) == 2
    assert difficulty([4, 1], PAPER_A_G) == Fraction(5, 2)
    assert supercategory_distribution([2, 2], 0) == [1]


def test_attributes_without_supercategory_count_as_their_own() -> None:
    cats = ["cutlery", None, "cutlery", "fruit", "", "cutlery", "fruit"]
    assert supercategory_sizes(cats) == [3, 2, 1, 1]
    assert supercategory_sizes([None, None, None]) == [1, 1, 1]


@pytest.mark.parametrize(("sizes", "a_g"), [([], 1), ([0, 2], 1), ([2, 2], 5), ([2, 2], -1)])
def test_invalid_groups_are_refused(sizes: list[int], a_g: int) -> None:
    with pytest.raises(ValueError):
        supercategory_distribution(sizes, a_g)


def test_expected_match_rate_follows_eq_1() -> None:
    # no super-categories: d = 1; 25 players, 2 labels, a_g = a_t = 5
    assert expected_match_rate(PAPER_CM, 25, 2, 5, 5) == pytest.approx(0.0241 * 25 / 2)
    # 10 attributes: only half of them fit a game
    assert expected_match_rate(PAPER_CM, 25, 2, 5, 10) == pytest.approx(0.0241 * 25 * 5 / (2 * 10))
    # harder group: d = 5/2
    rate = expected_match_rate(PAPER_CM, 25, 5, 5, 5, sizes=[4, 1])
    assert rate == pytest.approx(0.0241 * 25 * 5 / (2.5 * 5 * 5))
    assert expected_matches(PAPER_CM, 25, 5, 5, 5, 600.0, sizes=[4, 1]) == pytest.approx(rate * 600)
    assert expected_match_rate(PAPER_CM, 0, 3, 5, 5) == 0.0
    # a group smaller than a game instance is shown whole: a_g -> a_t (stiffness)
    assert expected_match_rate(PAPER_CM, 10, 1, 5, 3) == pytest.approx(0.0241 * 10)


def test_expected_match_rate_refuses_inconsistent_input() -> None:
    with pytest.raises(ValueError):
        expected_match_rate(PAPER_CM, 5, 0, 5, 5)
    with pytest.raises(ValueError):
        expected_match_rate(PAPER_CM, -1, 1, 5, 5)
    with pytest.raises(ValueError):
        expected_match_rate(PAPER_CM, 5, 1, 5, 6, sizes=[4, 1])  # sizes sum to 5, not 6
    with pytest.raises(ValueError):
        expected_match_rate(-0.1, 5, 1, 5, 5)


def test_eta_is_none_when_nobody_plays_or_nothing_is_asked() -> None:
    assert eta_seconds(5, PAPER_CM, 0, 2, 5, 5) is None
    assert eta_seconds(5, PAPER_CM, 25, 0, 5, 5) is None
    assert eta_seconds(5, 0.0, 25, 2, 5, 5) is None
    assert eta_seconds(0, PAPER_CM, 0, 0, 5, 5) == 0.0


def test_eta_inverts_the_expected_matches() -> None:
    eta = eta_seconds(5, PAPER_CM, 25, 2, 5, 10, sizes=[3, 3, 2, 1, 1])
    assert eta is not None
    assert expected_matches(PAPER_CM, 25, 2, 5, 10, eta, sizes=[3, 3, 2, 1, 1]) == pytest.approx(5)
    more_players = eta_seconds(5, PAPER_CM, 50, 2, 5, 10, sizes=[3, 3, 2, 1, 1])
    more_labels = eta_seconds(5, PAPER_CM, 25, 4, 5, 10, sizes=[3, 3, 2, 1, 1])
    assert more_players == pytest.approx(eta / 2)
    assert more_labels == pytest.approx(eta * 2)


def test_paper_constants() -> None:
    assert (PAPER_CM, PAPER_CM_SD, PAPER_A_G) == (0.0241, 0.00408, 5)


def synthetic_windows(seed: int, c_m: float, n: int) -> list[Window]:
    rng = np.random.default_rng(seed)
    groups = [None, (4, 1), (3, 3, 2, 1, 1), (5, 5, 5), (2,) * 5 + (1,) * 5]
    windows = []
    for _ in range(n):
        sizes = groups[int(rng.integers(len(groups)))]
        a_t = 5 * (1 + int(rng.integers(3))) if sizes is None else sum(sizes)
        template = Window(
            matches=0,
            players=float(rng.integers(2, 30)),
            labels=float(rng.integers(1, 6)),
            duration=float(rng.uniform(60, 600)),
            a_g=5,
            a_t=a_t,
            sizes=sizes,
        )
        matches = int(rng.poisson(c_m * template.exposure))
        windows.append(
            Window(matches, template.players, template.labels, template.duration, 5, a_t, sizes)
        )
    return windows


@pytest.mark.parametrize(("seed", "c_m"), [(1, 0.0241), (2, 0.01), (3, 0.05)])
def test_cm_estimator_recovers_a_known_constant(seed: int, c_m: float) -> None:
    windows = synthetic_windows(seed, c_m, 60)
    est = estimate_cm(windows)
    assert est is not None
    assert est.windows == 60
    assert est.c_m == pytest.approx(c_m, rel=0.05)
    assert abs(est.c_m - c_m) < 4 * est.se
    # Poisson data: the standard error is about c_m / sqrt(total matches)
    assert est.se == pytest.approx(c_m / math.sqrt(est.matches), rel=0.3)
    assert est.sd is not None and est.sd > 0
    assert est.matches == sum(w.matches for w in windows)


def test_cm_standard_error_covers_the_truth_in_repeated_experiments() -> None:
    covered = 0
    for seed in range(40):
        est = estimate_cm(synthetic_windows(100 + seed, PAPER_CM, 8))
        assert est is not None
        covered += abs(est.c_m - PAPER_CM) <= 1.96 * est.se
    assert covered >= 33  # nominal 95 % of 40 = 38


def test_overdispersed_data_widens_the_standard_error() -> None:
    base = [Window(50, 10, 2, 100, 5, 5), Window(50, 10, 2, 100, 5, 5)]
    noisy = [Window(10, 10, 2, 100, 5, 5), Window(90, 10, 2, 100, 5, 5)]
    a, b = estimate_cm(base), estimate_cm(noisy)
    assert a is not None and b is not None
    assert a.c_m == b.c_m
    assert b.se > a.se
    assert a.sd == 0.0


def test_cm_estimate_for_a_single_tracked_label() -> None:
    # following one label of four: its matches, exposure for one label
    w = Window(matches=30, players=20, labels=4, duration=300, a_g=5, a_t=5, tracked=1)
    est = estimate_cm([w])
    assert est is not None
    assert est.c_m == pytest.approx(30 / (20 * 300 / 4))
    assert est.sd is None
    assert est.exposure == pytest.approx(1500.0)


def test_no_data_gives_no_estimate() -> None:
    assert estimate_cm([]) is None
    assert estimate_cm([Window(0, 0, 1, 600, 5, 5)]) is None  # nobody played
    assert estimate_cm([Window(0, 10, 1, 600, 5, 5)]) is None  # below min_matches
    zero = estimate_cm([Window(0, 10, 1, 600, 5, 5)], min_matches=0)
    assert zero is not None and zero.c_m == 0.0


def test_windows_validate_their_fields() -> None:
    with pytest.raises(ValueError):
        Window(-1, 1, 1, 1, 5, 5)
    with pytest.raises(ValueError):
        Window(1, 1, 0, 1, 5, 5)
    with pytest.raises(ValueError):
        Window(1, 1, 1, 1, 5, 5, sizes=(2, 2))
    with pytest.raises(TypeError):
        Window(1.5, 1, 1, 1, 5, 5)  # type: ignore[arg-type]
