"""Majority aggregation, tie-breaking and the acceptance rule."""

from __future__ import annotations

from collections import Counter
from decimal import Decimal
from fractions import Fraction

import pytest
from hypothesis import given
from hypothesis import strategies as st

from crowdplatform.quality.majority import (
    MajorityResult,
    acceptance,
    as_fraction,
    majority,
    majority_vote,
    matches_needed,
)


def test_most_common_label_wins_with_its_share() -> None:
    winner, confidence, total = majority({"soft": 7, "hard": 2, "medium": 1})
    assert (winner, total) == ("soft", 10)
    assert confidence == pytest.approx(0.7)


def test_ties_go_to_the_lexicographically_smallest_label() -> None:
    assert majority({"spoon": 3, "fork": 3, "knife": 1}).winner == "fork"
    # independent of insertion order
    assert majority({"knife": 1, "fork": 3, "spoon": 3}).winner == "fork"
    assert majority({"b": 1, "a": 1}) == MajorityResult("a", 0.5, 2)


def test_no_votes_means_no_winner() -> None:
    assert majority({}) == MajorityResult(None, 0.0, 0)
    assert majority({"x": 0, "y": 0}) == MajorityResult(None, 0.0, 0)
    # a zero count never wins a tie it is not part of
    assert majority({"a": 0, "b": 2}).winner == "b"


def test_bad_counts_are_refused() -> None:
    with pytest.raises(ValueError):
        majority({"a": -1})
    with pytest.raises(TypeError):
        majority({"a": 1.5})  # type: ignore[dict-item]


def test_majority_vote_per_item() -> None:
    result = majority_vote({"img1": ["cup", "cup", "bowl"], "img2": ["bowl"], "img3": []})
    assert result["img1"].winner == "cup"
    assert result["img1"].confidence == pytest.approx(2 / 3)
    assert result["img2"] == MajorityResult("bowl", 1.0, 1)
    assert result["img3"] == MajorityResult(None, 0.0, 0)
    assert list(result) == ["img1", "img2", "img3"]


def test_acceptance_is_inclusive_at_exactly_the_threshold() -> None:
    assert acceptance({"bottle": 19, "can": 1}, 20, 0.95)
    assert not acceptance({"bottle": 18, "can": 1}, 20, 0.95)  # too few matches
    assert not acceptance({"bottle": 18, "can": 2}, 20, 0.95)  # 0.9 < 0.95
    # 0.9 as a float is slightly above 9/10 in binary; it still means 9/10 here
    assert acceptance({"a": 9, "b": 1}, 10, 0.9)
    assert acceptance({"a": 7, "b": 3}, 10, 0.7)
    assert not acceptance({"a": 3, "b": 2}, 5, Fraction(2, 3))  # 3/5 < 2/3
    assert acceptance({"b": 2, "a": 1}, 3, Fraction(2, 3))
    assert acceptance({"a": 2, "b": 1}, 3, Decimal("0.66"))
    assert not acceptance({"a": 2, "b": 1}, 3, Decimal("0.67"))


def test_acceptance_needs_min_matches_and_a_winner() -> None:
    assert acceptance({"a": 5}, 5, 0.95)
    assert not acceptance({"a": 4}, 5, 0.95)
    assert not acceptance({}, 0, 0.0)
    assert acceptance({"a": 1}, 0, 1.0)
    assert not acceptance({"a": 2, "b": 1}, 3, 1)


def test_a_tie_is_not_accepted_unless_allowed() -> None:
    counts = {"a": 2, "b": 2}
    assert not acceptance(counts, 4, 0.5)
    assert acceptance(counts, 4, 0.5, accept_ties=True)


@pytest.mark.parametrize("bad", [-0.01, 1.01, float("nan"), float("inf")])
def test_thresholds_outside_unit_interval_are_refused(bad: float) -> None:
    with pytest.raises(ValueError):
        acceptance({"a": 1}, 1, bad)


def test_min_matches_must_be_a_non_negative_integer() -> None:
    with pytest.raises(ValueError):
        acceptance({"a": 1}, -1, 0.5)
    with pytest.raises(TypeError):
        acceptance({"a": 1}, 1.0, 0.5)  # type: ignore[arg-type]


def test_as_fraction_reads_floats_as_their_decimals() -> None:
    assert as_fraction(0.95) == Fraction(19, 20)
    assert as_fraction(0.1) == Fraction(1, 10)
    assert as_fraction(1) == 1
    with pytest.raises(TypeError):
        as_fraction(True)


def test_matches_needed_counts_optimistic_further_votes() -> None:
    assert matches_needed({}, 5, 0.95) == 5
    assert matches_needed({"a": 3}, 5, 0.95) == 2
    assert matches_needed({"a": 5}, 5, 0.95) == 0
    # (3 + k) / (4 + k) >= 0.95  <=>  k >= 16
    assert matches_needed({"a": 3, "b": 1}, 5, 0.95) == 16
    # unanimity required after a dissent: impossible
    assert matches_needed({"a": 3, "b": 1}, 5, 1.0) is None
    # a tie at a 0.5 threshold needs one vote to break it
    assert matches_needed({"a": 2, "b": 2}, 4, 0.5) == 1
    assert matches_needed({"a": 2, "b": 2}, 4, 0.5, accept_ties=True) == 0


@given(
    counts=st.dictionaries(st.sampled_from("abcde"), st.integers(0, 30), max_size=5),
    min_matches=st.integers(0, 40),
    theta=st.fractions(min_value=0, max_value=Fraction(99, 100), max_denominator=100),
)
def test_matches_needed_is_the_smallest_sufficient_number(
    counts: dict[str, int], min_matches: int, theta: Fraction
) -> None:
    k = matches_needed(counts, min_matches, theta)
    assert k is not None
    leader = majority(counts).winner or ""
    after = Counter(counts)
    after[leader] += k
    assert acceptance(after, min_matches, theta)
    if k > 0:
        before = Counter(counts)
        before[leader] += k - 1
        assert not acceptance(before, min_matches, theta)


@given(st.lists(st.sampled_from(["x", "y", "z"]), max_size=40))
def test_winner_has_the_highest_count(labels: list[str]) -> None:
    counts = Counter(labels)
    winner, confidence, total = majority(counts)
    assert total == len(labels)
    if labels:
        assert winner is not None
        assert counts[winner] == max(counts.values())
        assert confidence == counts[winner] / total
        assert all(
            label > winner for label, c in counts.items() if c == counts[winner] and label != winner
        )
