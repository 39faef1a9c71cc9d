"""Wilson score interval (seed 001 eq. 6-7) against values computed by hand.

Hand computations, w± = (p̂ + z²/2n ± z·sqrt(p̂(1-p̂)/n + z²/4n²)) / (1 + z²/n):

* 8/10, z = 1.96: z² = 3.8416, denominator 1 + 0.38416 = 1.38416,
  centre (0.8 + 0.19208) / 1.38416 = 0.716738,
  radius 1.96 · sqrt(0.016 + 0.009604) / 1.38416 = 1.96 · 0.160012 / 1.38416 = 0.226587
  -> (0.49015, 0.94333).
* 0/10, z = 1.96: high = (0.19208 + 1.96 · sqrt(0.009604)) / 1.38416
  = (0.19208 + 0.19208) / 1.38416 = 0.27754; low = 0.
* 5/10, z = 1.96: centre 0.5; radius 1.96 · sqrt(0.025 + 0.009604) / 1.38416
  = 1.96 · 0.186022 / 1.38416 = 0.263413 -> (0.23659, 0.76341).
* 95/100, z = 1.96: denominator 1.038416, centre 0.969208 / 1.038416 = 0.933351,
  radius 1.96 · sqrt(0.000475 + 0.00009604) / 1.038416 = 0.045104 -> (0.88825, 0.97845).
* 1/2, z = 1: denominator 1.5, centre 0.75 / 1.5 = 0.5,
  radius sqrt(0.125 + 0.0625) / 1.5 = 1 / (2·sqrt 3) -> 0.5 ∓ 0.288675.
* 1/1, z = 1: denominator 2, centre 1.5 / 2 = 0.75, radius sqrt(0.25) / 2 = 0.25
  -> (0.5, 1.0); 0/1, z = 1 -> (0.0, 0.5) by symmetry.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from crowdplatform.quality.wilson import Z_95, wilson_interval, z_for_confidence


@pytest.mark.parametrize(
    ("k", "n", "z", "low", "high"),
    [
        (8, 10, 1.96, 0.49015, 0.94333),
        (0, 10, 1.96, 0.0, 0.27754),
        (5, 10, 1.96, 0.23659, 0.76341),
        (95, 100, 1.96, 0.88825, 0.97845),
        (1, 2, 1.0, 0.5 - 1 / (2 * math.sqrt(3)), 0.5 + 1 / (2 * math.sqrt(3))),
        (1, 1, 1.0, 0.5, 1.0),
        (0, 1, 1.0, 0.0, 0.5),
    ],
)
def test_matches_hand_computed_values(k: int, n: int, z: float, low: float, high: float) -> None:
    got = wilson_interval(k, n, z)
    assert got == pytest.approx((low, high), abs=5e-5)


def test_default_z_is_the_papers_95_percent() -> None:
    assert Z_95 == 1.96
    assert wilson_interval(8, 10) == wilson_interval(8, 10, 1.96)
    assert z_for_confidence(0.95) == pytest.approx(1.959964, abs=1e-6)
    assert z_for_confidence(0.99) == pytest.approx(2.575829, abs=1e-6)


def test_interval_depends_on_z() -> None:
    # The seed's typeset eq. 7 drops the z before the radical; Wilson's interval does
    # not: a larger z must give a wider interval.
    narrow = wilson_interval(8, 10, 1.0)
    wide = wilson_interval(8, 10, 2.576)
    assert wide[0] < narrow[0] and narrow[1] < wide[1]


def test_no_matches_means_no_information() -> None:
    assert wilson_interval(0, 0) == (0.0, 1.0)
    assert wilson_interval(0, 0, 3.0) == (0.0, 1.0)


@pytest.mark.parametrize("n", [1, 2, 3, 7, 10, 49, 1000, 10**9])
@pytest.mark.parametrize("z", [0.001, 1.0, 1.96, 3.3, 50.0])
def test_extreme_proportions_hit_the_bounds_exactly(n: int, z: float) -> None:
    low0, high0 = wilson_interval(0, n, z)
    assert low0 == 0.0 and 0.0 < high0 <= 1.0
    low1, high1 = wilson_interval(n, n, z)
    assert high1 == 1.0 and 0.0 <= low1 < 1.0


@pytest.mark.parametrize(
    ("k", "n", "z"),
    [
        (-1, 5, 1.96),
        (6, 5, 1.96),
        (0, -1, 1.96),
        (1, 2, 0.0),
        (1, 2, -1.0),
        (1, 2, math.nan),
        (1, 2, math.inf),
    ],
)
def test_invalid_input_is_refused(k: int, n: int, z: float) -> None:
    with pytest.raises(ValueError):
        wilson_interval(k, n, z)


def test_non_integers_are_refused() -> None:
    with pytest.raises(TypeError):
        wilson_interval(1.5, 3)  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        wilson_interval(True, 3)
    with pytest.raises(ValueError):
        z_for_confidence(1.0)


@given(
    n=st.integers(min_value=1, max_value=10_000),
    frac=st.floats(min_value=0.0, max_value=1.0),
    z=st.floats(min_value=0.01, max_value=10.0),
)
def test_interval_contains_the_estimate_and_stays_in_range(n: int, frac: float, z: float) -> None:
    k = round(frac * n)
    low, high = wilson_interval(k, n, z)
    p_hat = k / n
    assert 0.0 <= low <= p_hat + 1e-12
    assert p_hat - 1e-12 <= high <= 1.0
    # symmetry: failures' interval mirrors the successes' one
    mlow, mhigh = wilson_interval(n - k, n, z)
    assert low == pytest.approx(1.0 - mhigh, abs=1e-9)
    assert high == pytest.approx(1.0 - mlow, abs=1e-9)


@given(n=st.integers(min_value=1, max_value=500), k=st.integers(min_value=0, max_value=500))
def test_more_evidence_gives_a_narrower_interval(n: int, k: int) -> None:
    k = min(k, n)
    low, high = wilson_interval(k, n)
    low4, high4 = wilson_interval(4 * k, 4 * n)
    assert high4 - low4 < high - low
