"""Majority aggregation of categorical answers and the acceptance rule.

Used for game matches (seed 001: a label's attribute is its most common match,
confidence = that count / all matches) and for categorical HIT answers.

Choices made here (documented because the seeds leave them open):

* **Tie-breaking** is deterministic: among the labels tied for the highest count the
  lexicographically smallest one wins (plain ``str`` ordering, i.e. by code point).
  The result therefore never depends on dict or arrival order.
* Labels with a count of zero are ignored; with no votes at all there is no winner
  (``winner is None``, ``confidence == 0.0``).
* **Acceptance** (:func:`acceptance`) compares exactly, in rational arithmetic: a
  threshold given as a float is read as the decimal it was written as
  (``0.95`` means 19/20, ``0.9`` means 9/10), so 19 of 20 matches meets 0.95 and 9 of
  10 meets 0.9, inclusive. A tie for first place is not accepted unless
  ``accept_ties=True`` (only possible with thresholds <= 0.5).
"""

from __future__ import annotations

import math
import numbers
from collections import Counter
from collections.abc import Hashable, Iterable, Mapping
from decimal import Decimal
from fractions import Fraction
from typing import NamedTuple, TypeVar

__all__ = [
    "MajorityResult",
    "acceptance",
    "as_fraction",
    "majority",
    "majority_vote",
    "matches_needed",
]

K = TypeVar("K", bound=Hashable)

Threshold = float | Fraction | Decimal | int


class MajorityResult(NamedTuple):
    """Outcome of a majority vote; unpacks as ``winner, confidence, total``.

    Attributes
    ----------
    winner : str or None
        The most common label (ties: lexicographically smallest); ``None`` without votes.
    confidence : float
        ``count(winner) / total``, in [0, 1]; ``0.0`` without votes.
    total : int
        Number of votes counted.
    """

    winner: str | None
    confidence: float
    total: int


def as_fraction(value: Threshold) -> Fraction:
    """Read a threshold exactly as the decimal number it was written as.

    A float goes through its shortest round-tripping ``repr``, so ``0.9`` becomes
    ``Fraction(9, 10)`` rather than the binary value ``0.90000000000000002220...``.

    Parameters
    ----------
    value : float, Fraction, Decimal or int
        The threshold.

    Returns
    -------
    Fraction

    Raises
    ------
    ValueError
        If ``value`` is not finite (NaN or infinite).
    TypeError
        If ``value`` is not a real number (``bool`` is refused).
    """
    if isinstance(value, bool):
        raise TypeError("a threshold must be a number, not bool")
    if isinstance(value, Fraction):
        return value
    if isinstance(value, int):
        return Fraction(value)
    if isinstance(value, Decimal):
        if not value.is_finite():
            raise ValueError(f"threshold must be finite, got {value!r}")
        return Fraction(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"threshold must be finite, got {value!r}")
        return Fraction(repr(value))
    raise TypeError(f"a threshold must be a real number, got {type(value).__name__}")


def _validated(counts: Mapping[str, int]) -> dict[str, int]:
    out: dict[str, int] = {}
    for label, count in counts.items():
        if isinstance(count, bool) or not isinstance(count, numbers.Integral):
            raise TypeError(f"count for {label!r} must be an integer, got {count!r}")
        c = int(count)
        if c < 0:
            raise ValueError(f"count for {label!r} must be >= 0, got {c}")
        if c:
            out[label] = c
    return out


def _leaders(counts: dict[str, int]) -> tuple[list[str], int, int]:
    """Labels tied for the top count (sorted), that count, and the total."""
    total = sum(counts.values())
    if total == 0:
        return [], 0, 0
    top = max(counts.values())
    return sorted(label for label, c in counts.items() if c == top), top, total


def majority(counts: Mapping[str, int]) -> MajorityResult:
    """Most common label of a vote count.

    Parameters
    ----------
    counts : Mapping[str, int]
        Votes per label (e.g. a label's match counts per attribute). Counts must be
        non-negative integers; zero counts are ignored.

    Returns
    -------
    MajorityResult
        ``(winner, confidence, total)``; ties go to the lexicographically smallest
        label; no votes give ``(None, 0.0, 0)``.

    Raises
    ------
    ValueError
        If a count is negative.
    TypeError
        If a count is not an integer.
    """
    leaders, top, total = _leaders(_validated(counts))
    if not leaders:
        return MajorityResult(None, 0.0, 0)
    return MajorityResult(leaders[0], top / total, total)


def majority_vote(answers: Mapping[K, Iterable[str]]) -> dict[K, MajorityResult]:
    """Majority vote per item.

    Parameters
    ----------
    answers : Mapping[K, Iterable[str]]
        For every item, the labels its workers gave (one entry per answer).

    Returns
    -------
    dict[K, MajorityResult]
        The :func:`majority` of each item's labels, in the mapping's item order.
        An item with no answers gets ``(None, 0.0, 0)``.
    """
    return {item: majority(Counter(labels)) for item, labels in answers.items()}


def _check_thresholds(min_matches: int, accept_confidence: Threshold) -> Fraction:
    if isinstance(min_matches, bool) or not isinstance(min_matches, numbers.Integral):
        raise TypeError(f"min_matches must be an integer, got {min_matches!r}")
    if min_matches < 0:
        raise ValueError(f"min_matches must be >= 0, got {min_matches}")
    theta = as_fraction(accept_confidence)
    if not 0 <= theta <= 1:
        raise ValueError(f"accept_confidence must be in [0, 1], got {accept_confidence!r}")
    return theta


def acceptance(
    counts: Mapping[str, int],
    min_matches: int,
    accept_confidence: Threshold,
    *,
    accept_ties: bool = False,
) -> bool:
    """Whether a vote count is accepted (becomes ground truth).

    Accepted when there is a winner, ``total >= min_matches`` and
    ``count(winner) / total >= accept_confidence`` -- both inclusive, compared exactly
    (``count * den >= num * total`` with the threshold as a fraction ``num/den``).

    Parameters
    ----------
    counts : Mapping[str, int]
        Votes per label.
    min_matches : int
        Minimum number of votes, ``>= 0``.
    accept_confidence : float, Fraction, Decimal or int
        Minimum share of the winner, in [0, 1]; a float is read as its decimal
        (see :func:`as_fraction`).
    accept_ties : bool, default False
        Whether a tie for first place may be accepted (the tie-broken winner of
        :func:`majority` would then be the label). Only matters for thresholds <= 0.5.

    Returns
    -------
    bool

    Raises
    ------
    ValueError
        For negative counts, ``min_matches < 0`` or a threshold outside [0, 1].
    """
    theta = _check_thresholds(min_matches, accept_confidence)
    leaders, top, total = _leaders(_validated(counts))
    if not leaders or total < min_matches:
        return False
    if len(leaders) > 1 and not accept_ties:
        return False
    return top * theta.denominator >= theta.numerator * total


def matches_needed(
    counts: Mapping[str, int],
    min_matches: int,
    accept_confidence: Threshold,
    *,
    accept_ties: bool = False,
) -> int | None:
    """Fewest further votes that could make the count accepted.

    Optimistic: assumes every further vote goes to the current leader (with no votes
    yet, to whichever label comes first). This is what a time-to-acceptance estimate
    needs: the smallest ``k >= 0`` such that adding ``k`` votes for the leader makes
    :func:`acceptance` true.

    Parameters
    ----------
    counts, min_matches, accept_confidence, accept_ties
        As for :func:`acceptance`.

    Returns
    -------
    int or None
        ``0`` when already accepted; ``None`` when no number of votes can reach the
        threshold (``accept_confidence == 1`` after a dissenting vote).
    """
    theta = _check_thresholds(min_matches, accept_confidence)
    valid = _validated(counts)
    leaders, top, total = _leaders(valid)
    if acceptance(valid, min_matches, theta, accept_ties=accept_ties):
        return 0
    if theta == 1 and top < total:
        return None
    # top + k >= theta (total + k)  <=>  k (1 - theta) >= theta total - top
    k = max(min_matches - total, 1)
    if theta < 1:
        k = max(k, math.ceil((theta * total - top) / (1 - theta)))
    leader = leaders[0] if leaders else ""
    while True:  # at most a step or two more (ties, empty counts)
        trial = dict(valid)
        trial[leader] = trial.get(leader, 0) + k
        if acceptance(trial, min_matches, theta, accept_ties=accept_ties):
            return k
        k += 1
