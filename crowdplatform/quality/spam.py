"""Spam signals (seed 002 §II-C): wrong gold answers, copied answers, blank work.

Seed 002: spammers "submit blank annotations or do random things"; "submissions with
absolutely no work are rejected"; "spammers are identified by multiple incorrect
submissions"; a declared spammer has all work rejected and is blocked (that action
belongs to the Django services; this module only computes the signals).

Rules chosen here (all parameters are arguments, so campaigns can configure them):

* **Gold**: a worker is a spammer when they answered at least ``min_gold`` gold items
  (default 3) and their error rate on them is *strictly* above ``max_error_rate``
  (default 0.5), compared exactly in rational arithmetic. With the defaults that
  takes at least two wrong gold answers out of three -- "repeated" wrong answers,
  never a single slip.
* **Duplicates**: answers are canonicalised (JSON with sorted keys, no whitespace,
  sets sorted, tuples as lists) and hashed with SHA-256; a hash given by at least
  ``min_workers`` distinct workers (default 2) is reported with the set of those
  workers. This is a signal, not proof: on easy tasks honest workers agree exactly
  (same rating, same fully specified grid), so callers should apply it to answers with
  room for variation (outlines, free text, partially specified builds) or per HIT
  across different HITs, and exclude blank answers (``skip_blank=True``, default).
* **Gold, by a confidence bound** (:func:`is_spammer_wilson`, the rule to use): a worker
  is a spammer when they answered at least ``min_gold`` gold items (default 3) and the
  Wilson upper bound (z = 1.96) of their gold accuracy is below ``max_upper`` (default
  0.4): even the most favourable accuracy the data allows is poor. It is checked after
  every gold answer; a worker who passes each gold item with probability 0.9 is blocked
  with probability about 1e-6 over 200 gold answers (0.08 % at 0.7), while a random
  clicker on rate gold (about 7 % chance to pass, see below) is caught within 20 gold
  answers with probability about 0.98. For multiple-choice gold, where a random clicker
  passes ``1/K`` of the time, raise ``max_upper`` (with 4 options: 0.6 catches 95 %
  within 20 and blocks about 0.1 % of the 0.9 workers).
* **Tolerant gold** (:func:`ratings_match`, :func:`score_gold_with`): a rate answer
  matches a gold rating set when at least ``min_share`` (default 0.8, i.e. 8 of 10) of
  its ratings are within ``tolerance`` (default 1) of the gold ratings. Exact comparison
  of ten ratings declares honest raters spammers.
* **New accounts** (:func:`account_trusted`): a new account's game matches count only
  after it passed ``min_passed`` honeypots (default 3) with a pass share of at least
  ``min_reliability`` (default 0.75).
* **Blank work**: an answer is blank when it holds no content at all: ``None``, empty
  or whitespace-only strings, ``False``, numeric zero, and containers whose every
  element is blank (recursively; for mappings only the values count). A build grid of
  81 zeros with empty names is blank; an outline answer ``{"polygons": [],
  "all_done": True}`` is not (``True`` is content: the worker said there is nothing
  left to outline). Keys listed in ``ignore_keys`` (e.g. client metadata) are skipped.
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
from collections.abc import Callable, Collection, Hashable, Iterable, Mapping, Sequence, Set
from decimal import Decimal
from fractions import Fraction
from typing import Any, NamedTuple, TypeVar

from crowdplatform.quality.majority import Threshold, as_fraction
from crowdplatform.quality.wilson import Z_95, wilson_interval

__all__ = [
    "GoldScore",
    "account_trusted",
    "answer_digest",
    "canonical_answer",
    "duplicate_submissions",
    "gold_error_rate",
    "is_blank",
    "is_spammer",
    "is_spammer_wilson",
    "ratings_match",
    "score_gold",
    "score_gold_with",
]

W = TypeVar("W", bound=Hashable)
K = TypeVar("K", bound=Hashable)


class GoldScore(NamedTuple):
    """A worker's record on gold-standard items.

    Attributes
    ----------
    correct : int
        Gold items answered correctly.
    total : int
        Gold items answered.
    """

    correct: int
    total: int

    @property
    def errors(self) -> int:
        """Wrong gold answers."""
        return self.total - self.correct

    @property
    def error_rate(self) -> float:
        """``errors / total``; ``0.0`` when no gold was answered."""
        return gold_error_rate(self.correct, self.total)


def _check_record(correct: int, total: int) -> tuple[int, int]:
    for name, value in (("correct", correct), ("total", total)):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise TypeError(f"{name} must be an integer, got {value!r}")
    c, t = int(correct), int(total)
    if t < 0 or c < 0 or c > t:
        raise ValueError(f"need 0 <= correct <= total, got correct={c}, total={t}")
    return c, t


def score_gold(answers: Mapping[K, Any], gold: Mapping[K, Any]) -> GoldScore:
    """Compare a worker's answers with the gold answers.

    Parameters
    ----------
    answers : Mapping[K, Any]
        The worker's answer per item (any items; only gold ones are scored).
    gold : Mapping[K, Any]
        The correct answer per gold item. A ``frozenset``/``set`` value means "any of
        these is correct"; anything else is compared by canonical form
        (:func:`canonical_answer`), so ``{"a": 1, "b": 2}`` equals ``{"b": 2, "a": 1}``.

    Returns
    -------
    GoldScore
        ``(correct, total)`` over the gold items the worker answered.
    """
    correct = total = 0
    for item, answer in answers.items():
        if item not in gold:
            continue
        total += 1
        expected = gold[item]
        if isinstance(expected, Set):
            ok = canonical_answer(answer) in {canonical_answer(e) for e in expected}
        else:
            ok = canonical_answer(answer) == canonical_answer(expected)
        correct += ok
    return GoldScore(correct, total)


def gold_error_rate(correct: int, total: int) -> float:
    """Share of wrong gold answers.

    Parameters
    ----------
    correct : int
        Correct gold answers, ``0 <= correct <= total``.
    total : int
        Gold answers.

    Returns
    -------
    float
        ``(total - correct) / total``; ``0.0`` when ``total == 0`` (no evidence
        against the worker).
    """
    c, t = _check_record(correct, total)
    return 0.0 if t == 0 else (t - c) / t


def is_spammer(
    correct: int,
    total: int,
    max_error_rate: Threshold = 0.5,
    min_gold: int = 3,
) -> bool:
    """Whether a gold record declares the worker a spammer.

    Parameters
    ----------
    correct : int
        Correct gold answers.
    total : int
        Gold answers.
    max_error_rate : float, Fraction, Decimal or int, default 0.5
        Highest tolerated error rate, in [0, 1]; a worker strictly above it (and with
        enough gold) is a spammer. Compared exactly (a float is read as its decimal).
    min_gold : int, default 3
        Gold answers needed before any verdict (``>= 1``).

    Returns
    -------
    bool
        ``total >= min_gold and (total - correct) / total > max_error_rate``.
    """
    c, t = _check_record(correct, total)
    if isinstance(min_gold, bool) or not isinstance(min_gold, numbers.Integral) or min_gold < 1:
        raise ValueError(f"min_gold must be an integer >= 1, got {min_gold!r}")
    limit = as_fraction(max_error_rate)
    if not 0 <= limit <= 1:
        raise ValueError(f"max_error_rate must be in [0, 1], got {max_error_rate!r}")
    if t < min_gold:
        return False
    return (t - c) * limit.denominator > limit.numerator * t


def _check_count(name: str, value: int, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def is_spammer_wilson(
    correct: int,
    total: int,
    *,
    max_upper: float = 0.4,
    min_gold: int = 3,
    z: float = Z_95,
) -> bool:
    """Whether a gold record declares the worker a spammer, by a confidence bound.

    Parameters
    ----------
    correct : int
        Correct gold answers.
    total : int
        Gold answers.
    max_upper : float, default 0.4
        The worker is a spammer when the Wilson upper bound of their gold accuracy is
        strictly below this, in (0, 1].
    min_gold : int, default 3
        Gold answers needed before any verdict (``>= 1``).
    z : float, default 1.96
        z-score of the Wilson interval.

    Returns
    -------
    bool
        ``total >= min_gold and wilson_interval(correct, total, z)[1] < max_upper``.
    """
    c, t = _check_record(correct, total)
    _check_count("min_gold", min_gold, 1)
    if not 0 < max_upper <= 1:
        raise ValueError(f"max_upper must be in (0, 1], got {max_upper!r}")
    if t < min_gold:
        return False
    return wilson_interval(c, t, z)[1] < max_upper


def ratings_match(
    answer: Sequence[float],
    gold: Sequence[float],
    *,
    tolerance: float = 1,
    min_share: Threshold = 0.8,
) -> bool:
    """Tolerant gold matching for rate answers.

    Parameters
    ----------
    answer : sequence of numbers
        The worker's ratings (e.g. ten models rated 1..5).
    gold : sequence of numbers
        The gold ratings, same length.
    tolerance : float, default 1
        A rating is right when ``|answer - gold| <= tolerance``.
    min_share : float, Fraction, Decimal or int, default 0.8
        Share of ratings that must be right, compared exactly (8 of 10 meets 0.8).

    Returns
    -------
    bool
        False when the lengths differ or a rating is missing (``None``).
    """
    share = as_fraction(min_share)
    if not 0 <= share <= 1:
        raise ValueError(f"min_share must be in [0, 1], got {min_share!r}")
    if tolerance < 0:
        raise ValueError(f"tolerance must be >= 0, got {tolerance!r}")
    if len(answer) != len(gold) or not gold:
        return False
    right = 0
    for a, g in zip(answer, gold, strict=True):
        if a is None or isinstance(a, bool) or not isinstance(a, numbers.Real):
            return False
        right += abs(float(a) - float(g)) <= tolerance
    return right * share.denominator >= share.numerator * len(gold)


def score_gold_with(
    answers: Mapping[K, Any],
    gold: Mapping[K, Any],
    match: Callable[[Any, Any], bool],
) -> GoldScore:
    """:func:`score_gold` with a per-kind matcher.

    Parameters
    ----------
    answers, gold : Mapping[K, Any]
        As for :func:`score_gold`.
    match : callable (answer, gold) -> bool
        E.g. :func:`ratings_match` for rate answers, a translation-invariant grid
        comparison for build answers.

    Returns
    -------
    GoldScore
    """
    correct = total = 0
    for item, answer in answers.items():
        if item in gold:
            total += 1
            correct += bool(match(answer, gold[item]))
    return GoldScore(correct, total)


def account_trusted(
    passed: int,
    seen: int,
    *,
    min_passed: int = 3,
    min_reliability: Threshold = 0.75,
) -> bool:
    """Whether a (new) account's matches count: enough honeypots passed, reliably.

    Parameters
    ----------
    passed : int
        Honeypots the account matched correctly.
    seen : int
        Honeypots it matched at all (``passed <= seen``).
    min_passed : int, default 3
        Honeypots to pass before any match counts (``>= 0``).
    min_reliability : float, Fraction, Decimal or int, default 0.75
        Lowest pass share ``passed / seen``, compared exactly.

    Returns
    -------
    bool
        ``passed >= min_passed and passed / seen >= min_reliability`` (with nothing
        seen and ``min_passed == 0``: True).
    """
    p, s = _check_record(passed, seen)
    _check_count("min_passed", min_passed, 0)
    limit = as_fraction(min_reliability)
    if not 0 <= limit <= 1:
        raise ValueError(f"min_reliability must be in [0, 1], got {min_reliability!r}")
    if p < min_passed:
        return False
    return s == 0 or p * limit.denominator >= limit.numerator * s


def _jsonable(value: Any) -> Any:
    """Map an answer onto plain JSON types in a canonical way."""
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, float | Decimal | Fraction | numbers.Real):
        f = float(value)
        if not math.isfinite(f):
            raise ValueError(f"answers must not contain NaN or infinity, got {value!r}")
        return int(f) if f.is_integer() else f
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, Set):
        items = [_jsonable(v) for v in value]
        return sorted(items, key=lambda v: json.dumps(v, sort_keys=True))
    if isinstance(value, Iterable):
        return [_jsonable(v) for v in value]
    raise TypeError(f"cannot canonicalise an answer of type {type(value).__name__}")


def canonical_answer(answer: Any) -> str:
    """Canonical JSON text of an answer.

    Keys sorted, no whitespace, non-ASCII kept as is, tuples as lists, sets sorted,
    numbers that are whole written as integers (``3.0`` and ``3`` are the same answer).

    Parameters
    ----------
    answer : Any
        JSON-like data: None, bool, numbers, str, mappings, sequences, sets.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        If the answer contains NaN or an infinity.
    TypeError
        If it contains something that is not JSON-like.
    """
    return json.dumps(_jsonable(answer), sort_keys=True, separators=(",", ":"), ensure_ascii=False)


def answer_digest(answer: Any) -> str:
    """SHA-256 hex digest of :func:`canonical_answer`."""
    return hashlib.sha256(canonical_answer(answer).encode("utf-8")).hexdigest()


def duplicate_submissions(
    submissions: Iterable[tuple[W, Any]],
    *,
    min_workers: int = 2,
    skip_blank: bool = True,
) -> dict[str, frozenset[W]]:
    """Identical answers submitted by several workers (accounts).

    Parameters
    ----------
    submissions : iterable of (worker, answer)
        One pair per submission. To look for copies within one HIT or across HITs,
        pass the submissions of that scope.
    min_workers : int, default 2
        Distinct workers needed for an answer to be reported (``>= 2``).
    skip_blank : bool, default True
        Ignore blank answers (:func:`is_blank`); those are rejected on their own.

    Returns
    -------
    dict[str, frozenset]
        :func:`answer_digest` -> the workers who submitted that exact answer, only for
        digests with at least ``min_workers`` workers. One worker repeating their own
        answer is not reported.
    """
    if isinstance(min_workers, bool) or not isinstance(min_workers, int) or min_workers < 2:
        raise ValueError(f"min_workers must be an integer >= 2, got {min_workers!r}")
    by_digest: dict[str, set[W]] = {}
    for worker, answer in submissions:
        if skip_blank and is_blank(answer):
            continue
        by_digest.setdefault(answer_digest(answer), set()).add(worker)
    return {d: frozenset(ws) for d, ws in by_digest.items() if len(ws) >= min_workers}


def is_blank(answer: Any, *, ignore_keys: Collection[str] = ()) -> bool:
    """Whether an answer holds no work at all.

    Parameters
    ----------
    answer : Any
        JSON-like answer.
    ignore_keys : collection of str, optional
        Mapping keys (at any depth) whose values are not work, e.g. ``"client"``.

    Returns
    -------
    bool
        True for ``None``, ``False``, zero, empty/whitespace strings, and containers
        whose elements (mapping values) are all blank.
    """
    if answer is None:
        return True
    if isinstance(answer, bool):
        return not answer
    if isinstance(answer, str):
        return not answer.strip()
    if isinstance(answer, numbers.Complex):
        return answer == 0
    if isinstance(answer, Mapping):
        return all(
            is_blank(v, ignore_keys=ignore_keys) for k, v in answer.items() if k not in ignore_keys
        )
    if isinstance(answer, Iterable):
        return all(is_blank(v, ignore_keys=ignore_keys) for v in answer)
    return False
