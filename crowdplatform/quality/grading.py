"""Grading (seed 002 §II-C, §III-F): grade sets, mean grades, Bradley–Terry, winners.

A grading campaign shows items (candidate models, other workers' submissions) in sets
of ``k`` (4 in the seed, 4-10 allowed), each graded 1 (bad) ... 10 (perfect), with the
instruction that the better-looking item must score higher. Every item is shown ``r``
times (3 in the seed), never twice in one set.

Design
------
:func:`design_grade_sets` deals ``r`` independently shuffled rounds of all items into
consecutive sets of ``k``. A set that straddles two rounds could repeat an item, so each
round after the first starts with items the previous round's tail does not hold (there
are always enough when ``k <= n``); the order within each round is otherwise random.
It needs ``k <= n`` and ``k`` to divide ``n·r`` (else some set would be short); it raises
:class:`GradeDesignError` saying so otherwise.

Aggregation
-----------
* :func:`grade_summary`: per item the number of grades, mean, standard deviation,
  spread (max - min, for the supervisor's queue) and an interval for the mean: Student's
  t (default), or ``"wilson"``, Wilson's score interval on the grade rescaled to [0, 1]
  with the number of grades as ``n`` (narrower than t for few grades near the ends of the
  scale, never outside it). Both are clipped to the scale; a single grade gives the whole
  scale, and equal grades give a zero-width t interval (the Wilson form keeps a width).
* :class:`BradleyTerry`: within every graded set, a higher grade is a win over each
  lower one, a tie half a win each way. Strengths ``p_i`` maximise the Bradley–Terry
  likelihood ``P(i beats j) = p_i / (p_i + p_j)`` by Hunter's (2004) MM iteration,
  vectorised with ``bincount``; a prior of ``prior`` wins and ``prior`` losses against a
  fixed reference item of strength 1 keeps strengths finite for items that never (or
  always) won and ties the scale.
* :func:`best_per_group`: the highest mean per group wins; a best below ``threshold``
  (6 in the seed) makes the group **unusable**.
* :func:`trivial_grading`: the same grade for every item of a set is trivial work.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping, Sequence
from typing import Literal, NamedTuple, TypeVar

import numpy as np
import numpy.typing as npt
from scipy import sparse, stats
from scipy.sparse import csgraph

__all__ = [
    "DEFAULT_SCALE",
    "BradleyTerry",
    "GradeDesignError",
    "GroupWinner",
    "ItemGrade",
    "best_per_group",
    "design_grade_sets",
    "grade_summary",
    "grade_verdict",
    "needs_adjudication",
    "pairwise_wins",
    "trivial_grading",
]

H = TypeVar("H", bound=Hashable)
G = TypeVar("G", bound=Hashable)
FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

#: The seed's grade scale: 1 (bad) to 10 (perfect).
DEFAULT_SCALE: tuple[float, float] = (1.0, 10.0)


class GradeDesignError(ValueError):
    """The requested grade sets cannot be built."""


def design_grade_sets(
    items: Sequence[H],
    set_size: int = 4,
    repeats: int = 3,
    random_state: int | np.random.Generator | None = None,
) -> list[list[H]]:
    """Shuffle items into sets so that each is shown ``repeats`` times, never twice in a set.

    Parameters
    ----------
    items : sequence of hashable, length n
        Distinct items to grade.
    set_size : int, default 4
        Items per set, 4..10.
    repeats : int, default 3
        Times every item is shown (>= 1).
    random_state : int, numpy Generator or None

    Returns
    -------
    list of list
        ``n * repeats / set_size`` sets, in random order, items in random positions.

    Raises
    ------
    GradeDesignError
        When ``set_size`` is outside 4..10, ``repeats < 1``, items repeat, there are fewer
        items than ``set_size``, or ``set_size`` does not divide ``n * repeats``.
    """
    pool = list(items)
    n, k, r = len(pool), set_size, repeats
    if not 4 <= k <= 10:
        raise GradeDesignError(f"set size must be between 4 and 10, got {k}")
    if r < 1:
        raise GradeDesignError(f"every item must be shown at least once, got repeats={r}")
    if len(set(pool)) != n:
        raise GradeDesignError("items must be distinct")
    if n < k:
        raise GradeDesignError(
            f"{n} items cannot fill a set of {k} without showing one twice; "
            f"use a set size of at most {n} or add items"
        )
    if (n * r) % k:
        options = [kk for kk in range(4, 11) if kk <= n and (n * r) % kk == 0]
        hint = f"set sizes that fit: {options}" if options else "add or remove items"
        raise GradeDesignError(
            f"{n} items shown {r} times make {n * r} places, not a multiple of the set size "
            f"{k}; {hint}"
        )
    rng = np.random.default_rng(random_state)
    sequence = np.empty(n * r, dtype=np.intp)
    for round_ in range(r):
        perm = rng.permutation(n)
        start = round_ * n
        t = start % k  # items of the previous round in the set this round starts in
        if round_ and t:
            tail = sequence[start - t : start]
            clash = np.isin(perm, tail)
            need = k - t  # this round's items in the straddling set
            safe = np.flatnonzero(~clash)[:need]
            rest = np.setdiff1d(np.arange(n), safe, assume_unique=True)
            perm = np.concatenate([perm[safe], perm[rest]])
        sequence[start : start + n] = perm
    sets = sequence.reshape(-1, k)
    sets = sets[rng.permutation(len(sets))]
    sets = np.take_along_axis(sets, rng.permuted(np.tile(np.arange(k), (len(sets), 1)), axis=1), 1)
    return [[pool[i] for i in row] for row in sets.tolist()]


class ItemGrade(NamedTuple):
    """Grades of one item: count, mean, sample std, spread (max - min), interval."""

    n: int
    mean: float
    std: float
    spread: float
    low: float
    high: float


def _check_answers(
    answers: Sequence[Mapping[H, float]], scale: tuple[float, float]
) -> list[dict[H, float]]:
    lo, hi = scale
    out = []
    for s, answer in enumerate(answers):
        grades = {item: float(g) for item, g in answer.items()}
        for item, g in grades.items():
            if not (math.isfinite(g) and lo <= g <= hi):
                raise ValueError(f"set {s}: grade {g!r} for {item!r} is outside {lo:g}..{hi:g}")
        out.append(grades)
    return out


def grade_summary(
    answers: Sequence[Mapping[H, float]],
    *,
    confidence: float = 0.95,
    method: Literal["t", "wilson"] = "t",
    scale: tuple[float, float] = DEFAULT_SCALE,
) -> dict[H, ItemGrade]:
    """Mean grade of every item with an interval and the spread of its grades.

    Parameters
    ----------
    answers : sequence of mapping item -> grade
        One mapping per graded set (one worker's answer).
    confidence : float, default 0.95
    method : {"t", "wilson"}, default "t"
        Interval for the mean (see the module notes).
    scale : (float, float), default (1, 10)

    Returns
    -------
    dict item -> ItemGrade
        In order of first appearance.
    """
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    lo, hi = scale
    grades: dict[H, list[float]] = {}
    for answer in _check_answers(answers, scale):
        for item, g in answer.items():
            grades.setdefault(item, []).append(g)
    z = float(stats.norm.ppf(0.5 + confidence / 2))
    out: dict[H, ItemGrade] = {}
    for item, values in grades.items():
        v = np.asarray(values)
        n = v.size
        mean = float(v.mean())
        std = float(v.std(ddof=1)) if n > 1 else 0.0
        if n < 2:
            low, high = lo, hi
        elif method == "t":
            half = float(stats.t.ppf(0.5 + confidence / 2, n - 1)) * std / math.sqrt(n)
            low, high = max(lo, mean - half), min(hi, mean + half)
        elif method == "wilson":
            p = (mean - lo) / (hi - lo)
            denom = 1 + z * z / n
            centre = (p + z * z / (2 * n)) / denom
            radius = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
            low = lo + (hi - lo) * max(0.0, centre - radius)
            high = lo + (hi - lo) * min(1.0, centre + radius)
        else:
            raise ValueError(f"method must be 't' or 'wilson', got {method!r}")
        out[item] = ItemGrade(n, mean, std, float(v.max() - v.min()), low, high)
    return out


def pairwise_wins(
    answers: Sequence[Mapping[H, float]], *, scale: tuple[float, float] = DEFAULT_SCALE
) -> tuple[list[H], IntArray, IntArray, FloatArray]:
    """Within-set comparisons: each pair of a set, the higher grade wins.

    Parameters
    ----------
    answers : sequence of mapping item -> grade
    scale : (float, float), default (1, 10)

    Returns
    -------
    items : list
        Item ids in order of first appearance.
    winner, loser : ndarray of int, shape (n_pairs,)
        Indices into ``items``; a tie appears twice, once each way.
    weight : ndarray of float64, shape (n_pairs,)
        1 for a win, 0.5 for each half of a tie.
    """
    items: list[H] = []
    index: dict[H, int] = {}
    ids_list: list[int] = []
    grade_list: list[float] = []
    set_list: list[int] = []
    for s, answer in enumerate(_check_answers(answers, scale)):
        for item, grade in answer.items():
            if item not in index:
                index[item] = len(items)
                items.append(item)
            ids_list.append(index[item])
            grade_list.append(grade)
            set_list.append(s)
    ids = np.asarray(ids_list, dtype=np.intp)
    g = np.asarray(grade_list, dtype=np.float64)
    sid = np.asarray(set_list, dtype=np.intp)
    # All ordered pairs (a, b), a != b, within one set: sort by set, pair by offsets.
    order = np.argsort(sid, kind="stable")
    ids, g, sid = ids[order], g[order], sid[order]
    starts = np.searchsorted(sid, sid, side="left")
    ends = np.searchsorted(sid, sid, side="right")
    sizes = ends - starts
    a = np.repeat(np.arange(ids.size), sizes)
    b = np.repeat(starts, sizes) + (np.arange(a.size) - np.repeat(np.cumsum(sizes) - sizes, sizes))
    keep = a != b
    a, b = a[keep], b[keep]
    wins = g[a] > g[b]
    ties = (g[a] == g[b]) & (a < b)
    winner = np.concatenate([ids[a[wins]], ids[a[ties]], ids[b[ties]]])
    loser = np.concatenate([ids[b[wins]], ids[b[ties]], ids[a[ties]]])
    weight = np.concatenate([np.ones(int(wins.sum())), np.full(2 * int(ties.sum()), 0.5)])
    return items, winner, loser, weight


class BradleyTerry:
    """Bradley–Terry strengths from within-set grade orders (MM algorithm).

    Parameters
    ----------
    prior : float, default 0.5
        Virtual wins and losses of every item against a reference of strength 1.
        0 is allowed only when every item beats every other through a chain of wins.
    max_iter : int, default 1000
    tol : float, default 1e-9
        Stop when no log-strength changes by more.

    Attributes
    ----------
    items_ : list
        Item ids in order of first appearance.
    strength_ : ndarray of float64, shape (n_items,)
        ``log p_i``; 0 is the reference item, ``strength_[i] - strength_[j]`` is the log
        odds that ``i`` beats ``j``.
    n_iter_ : int
    """

    def __init__(self, prior: float = 0.5, max_iter: int = 1000, tol: float = 1e-9) -> None:
        self.prior = prior
        self.max_iter = max_iter
        self.tol = tol

    def fit(
        self, answers: Sequence[Mapping[H, float]], *, scale: tuple[float, float] = DEFAULT_SCALE
    ) -> BradleyTerry:
        """Fit from graded sets (one mapping item -> grade per set).

        Returns
        -------
        self
        """
        items, winner, loser, weight = pairwise_wins(answers, scale=scale)
        self.items_ = items
        self.strength_, self.n_iter_ = _bt_mm(
            len(items), winner, loser, weight, self.prior, self.max_iter, self.tol
        )
        return self

    def scores(self) -> dict[Hashable, float]:
        """Strength per item (log scale), as a dict."""
        return {item: float(s) for item, s in zip(self.items_, self.strength_, strict=True)}


def _bt_mm(
    n: int,
    winner: IntArray,
    loser: IntArray,
    weight: FloatArray,
    prior: float,
    max_iter: int,
    tol: float,
) -> tuple[FloatArray, int]:
    if prior < 0:
        raise ValueError(f"prior must be >= 0, got {prior}")
    wins = np.bincount(winner, weights=weight, minlength=n) + prior
    if prior == 0 and n > 1:
        # Hunter (2004): the MLE exists iff every item beats every other through a chain
        # of wins, i.e. the win graph is strongly connected.
        graph = sparse.coo_matrix((weight, (winner, loser)), shape=(n, n)).tocsr()
        parts, _ = csgraph.connected_components(graph, directed=True, connection="strong")
        if parts > 1:
            raise ValueError(
                "with prior=0 every item must beat every other one through a chain of wins "
                "(else some strength is infinite); use prior > 0"
            )
    p = np.ones(n)
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007
        inv = weight / (p[winner] + p[loser])
        denom = (
            np.bincount(winner, weights=inv, minlength=n)
            + np.bincount(loser, weights=inv, minlength=n)
            + 2 * prior / (p + 1.0)
        )
        new = wins / denom
        if prior == 0:
            new /= np.exp(np.log(new).mean())  # no reference: fix the geometric mean
        change = float(np.abs(np.log(new) - np.log(p)).max()) if n else 0.0
        p = new
        if change < tol:
            break
    return np.log(p), it


class GroupWinner(NamedTuple):
    """The best item of a group, its score and whether the group is unusable."""

    item: Hashable
    score: float
    unusable: bool


def best_per_group(
    scores: Mapping[H, float] | Mapping[H, ItemGrade],
    groups: Mapping[H, G],
    *,
    threshold: float = 6.0,
) -> dict[G, GroupWinner]:
    """Winner per group (e.g. per object, among its candidate models).

    Parameters
    ----------
    scores : mapping item -> mean grade (or :class:`ItemGrade`, its mean is used)
    groups : mapping item -> group
        Items without a score are ignored.
    threshold : float, default 6.0
        A group whose best score is below it is unusable (seed 002: "best model scored
        below 6").

    Returns
    -------
    dict group -> GroupWinner
        Ties go to the item listed first in ``groups``.
    """
    best: dict[G, tuple[H, float]] = {}
    for item, group in groups.items():
        if item not in scores:
            continue
        raw = scores[item]
        value = raw.mean if isinstance(raw, ItemGrade) else float(raw)
        if group not in best or value > best[group][1]:
            best[group] = (item, value)
    return {g: GroupWinner(item, value, value < threshold) for g, (item, value) in best.items()}


def needs_adjudication(summary: Mapping[H, ItemGrade], *, max_spread: float = 4.0) -> list[H]:
    """Items whose grades disagree: spread strictly above ``max_spread``, widest first."""
    flagged = [(item, g.spread) for item, g in summary.items() if g.spread > max_spread]
    flagged.sort(key=lambda t: -t[1])
    return [item for item, _ in flagged]


def grade_verdict(
    grade: ItemGrade | float, *, approve_at: float = 6.0, reject_below: float = 4.0
) -> Literal["approve", "reject", "undecided"]:
    """Turn a graded submission's mean into a review decision.

    Parameters
    ----------
    grade : ItemGrade or float
    approve_at : float, default 6.0
        Approve when the mean is at least this.
    reject_below : float, default 4.0
        Reject when the mean is below this; in between a person decides.
    """
    if reject_below > approve_at:
        raise ValueError("reject_below must not exceed approve_at")
    mean = grade.mean if isinstance(grade, ItemGrade) else float(grade)
    if mean >= approve_at:
        return "approve"
    if mean < reject_below:
        return "reject"
    return "undecided"


def trivial_grading(answer: Mapping[Hashable, float] | Sequence[float]) -> str | None:
    """Why a graded set is trivial work (every item the same grade), or ``None``.

    Parameters
    ----------
    answer : mapping item -> grade, or the grades

    Returns
    -------
    str or None
        A reason the worker can read; ``None`` for fewer than 2 grades.
    """
    values = list(answer.values()) if isinstance(answer, Mapping) else list(answer)
    if len(values) >= 2 and len({float(v) for v in values}) == 1:
        return (
            f"every item got the same grade ({float(values[0]):g}); better ones must score higher"
        )
    return None
