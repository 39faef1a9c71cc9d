"""The matching-rate model of seed 001 §3 (eq. 1-5) and its live calibration.

The model
---------
Assuming every player matches at a constant rate, the expected number of matches
``m`` that one submitted label (label request) receives over a time ``t`` is (eq. 1)

.. math:: m = \\frac{c_m \\cdot p \\cdot a_g}{d \\cdot l \\cdot a_t} \\cdot t

with

* ``c_m`` -- the matching constant of the game format, in s⁻¹ (paper: 0.0241 s⁻¹,
  sd 0.00408 s⁻¹ over its test cases; :data:`PAPER_CM`, :data:`PAPER_CM_SD`);
* ``p`` -- the number of active players;
* ``a_g`` -- the number of attributes sampled into each game instance (5 in the paper);
* ``a_t`` -- the total number of attributes in the attribute group;
* ``l`` -- the number of active labels (open requests of the group, which share the
  players' attention);
* ``d`` -- the matching difficulty;
* ``t`` -- time, in seconds.

``a_g / a_t`` is the matching capacity: the chance that a request's true attribute is
among the attributes of a game instance. The difficulty (eq. 2) is
``d = a_g / E[s_g]``, where ``s_g`` is the number of distinct super-categories among the
``a_g`` sampled attributes (a game whose attributes all share one super-category, such
as fork, knife and spoon in *cutlery*, is harder). ``d`` runs from 1 (every sampled
attribute in its own super-category) to ``a_g`` (all in one). With a uniformly random
sample of ``a_g`` of the ``a_t`` attributes (eq. 3-4)

.. math:: E[s_g] = \\sum_{i=1}^{a_g} i \\cdot P(s_g = i \\mid a_g), \\qquad
          P(s_g = i \\mid a_g) = \\frac{[x^{a_g} y^i]\\, G(x, y)}{\\binom{a_t}{a_g}}

and the generating function (eq. 5), over the super-categories ``S`` with sizes
``s_i`` (attributes per super-category, ``Σ s_i = a_t``), is

.. math:: G(x, y) = \\prod_{i=1}^{|S|} \\Bigl(1 + \\sum_{j=1}^{s_i}
          \\binom{s_i}{j} x^j y\\Bigr)

-- each super-category contributes either nothing (1) or ``j >= 1`` of its attributes
(``C(s_i, j)`` ways, ``x^j``) and then counts once (``y``). We expand it in exact
integer arithmetic and return probabilities as :class:`~fractions.Fraction`.

Choices (where the paper is silent)
-----------------------------------
* An attribute with no super-category is its own super-category of size 1
  (:func:`supercategory_sizes` does that mapping). A group with no super-categories at
  all therefore has ``d = 1``.
* ``a_g > a_t``: a game cannot show more attributes than the group has, so the server
  shows all of them; the rate functions (:func:`expected_match_rate`,
  :func:`eta_seconds`, :class:`Window`) use ``min(a_g, a_t)`` as the effective
  ``a_g``. The combinatorial functions (:func:`supercategory_distribution` and
  friends) refuse ``a_g > a_t`` instead, since the sample is then undefined.
* Calibration (:func:`estimate_cm`): each observed window's matches are modelled as
  Poisson with mean ``c_m · e`` where ``e`` is the window's exposure (eq. 1 without
  ``c_m``, times the labels counted). The maximum-likelihood estimate is the ratio
  estimator ``ĉ = Σ matches / Σ e`` (equivalently weighted least squares through the
  origin with Poisson weights). Its standard error is the Poisson one
  ``sqrt(ĉ / Σ e)``, inflated by the Pearson dispersion
  ``φ = Σ (N - ĉe)² / (ĉe) / (n - 1)`` when there are two or more windows and
  ``φ > 1`` (quasi-Poisson). ``sd`` is, for comparison with the paper's 0.00408, the
  sample standard deviation of the per-window estimates ``N / e``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache
from math import comb
from typing import NamedTuple

__all__ = [
    "PAPER_A_G",
    "PAPER_CM",
    "PAPER_CM_SD",
    "CmEstimate",
    "Window",
    "difficulty",
    "estimate_cm",
    "eta_seconds",
    "expected_match_rate",
    "expected_matches",
    "expected_supercategories",
    "supercategory_distribution",
    "supercategory_sizes",
]

#: Matching constant estimated in seed 001 §5.1, in s⁻¹.
PAPER_CM: float = 0.0241
#: Standard deviation of that estimate over the paper's test cases, in s⁻¹.
PAPER_CM_SD: float = 0.00408
#: Attributes per game instance in the paper's experiments.
PAPER_A_G: int = 5


def supercategory_sizes(supercategories: Iterable[str | None]) -> list[int]:
    """Super-category sizes from each attribute's super-category.

    Parameters
    ----------
    supercategories : iterable of str or None
        One entry per attribute of the group: its super-category name, or ``None`` /
        ``""`` for none, in which case the attribute is its own super-category.

    Returns
    -------
    list of int
        The sizes ``s_i``, named super-categories first (in order of first
        appearance), then one ``1`` per attribute without one; they sum to ``a_t``.
    """
    named: dict[str, int] = {}
    singles = 0
    for sc in supercategories:
        if sc:
            named[sc] = named.get(sc, 0) + 1
        else:
            singles += 1
    return [*named.values(), *([1] * singles)]


def _check_int(name: str, value: int, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def _check_sizes(sizes: Sequence[int]) -> list[int]:
    out = [_check_int("super-category size", s, 1) for s in sizes]
    if not out:
        raise ValueError("an attribute group needs at least one attribute")
    return out


def _generating_coefficients(sizes: Sequence[int], a_g: int) -> list[int]:
    """``[x^{a_g} y^i] G(x, y)`` for ``i = 0..a_g``, exactly, by polynomial products.

    ``poly[m][n]`` is the coefficient of ``x^m y^n``; x-degrees above ``a_g`` are
    dropped as they are irrelevant to the coefficient wanted.
    """
    poly = [[0] * (a_g + 1) for _ in range(a_g + 1)]
    poly[0][0] = 1
    for s in sizes:
        new = [row[:] for row in poly]  # the factor's "1" term
        for j in range(1, min(s, a_g) + 1):
            ways = comb(s, j)
            for m in range(a_g - j + 1):
                src = poly[m]
                dst = new[m + j]
                for n in range(a_g):
                    if src[n]:
                        dst[n + 1] += ways * src[n]
        poly = new
    return poly[a_g]


def supercategory_distribution(sizes: Sequence[int], a_g: int) -> list[Fraction]:
    """Distribution of the number of super-categories in a game instance (eq. 4-5).

    Parameters
    ----------
    sizes : sequence of int
        Super-category sizes ``s_i >= 1`` (see :func:`supercategory_sizes`);
        ``a_t = sum(sizes)``.
    a_g : int
        Attributes sampled per game instance, ``0 <= a_g <= a_t``.

    Returns
    -------
    list of Fraction, length ``a_g + 1``
        Element ``i`` is ``P(s_g = i | a_g)``; they sum to exactly 1. Element 0 is 0
        unless ``a_g == 0``.

    Raises
    ------
    ValueError
        If a size is < 1, ``sizes`` is empty, or ``a_g`` is outside ``[0, a_t]``.
    """
    sz = _check_sizes(sizes)
    a_t = sum(sz)
    _check_int("a_g", a_g, 0)
    if a_g > a_t:
        raise ValueError(f"a_g ({a_g}) must not exceed a_t ({a_t})")
    coefficients = _generating_coefficients(sz, a_g)
    samples = comb(a_t, a_g)
    assert sum(coefficients) == samples  # every sample is counted exactly once
    return [Fraction(c, samples) for c in coefficients]


def expected_supercategories(sizes: Sequence[int], a_g: int) -> Fraction:
    """``E[s_g]`` (eq. 3): expected number of distinct super-categories in a game.

    Parameters
    ----------
    sizes : sequence of int
        Super-category sizes; ``a_t = sum(sizes)``.
    a_g : int
        Attributes per game instance, ``0 <= a_g <= a_t``.

    Returns
    -------
    Fraction
    """
    return sum((i * p for i, p in enumerate(supercategory_distribution(sizes, a_g))), Fraction(0))


def difficulty(sizes: Sequence[int], a_g: int) -> Fraction:
    """Matching difficulty ``d = a_g / E[s_g]`` (eq. 2), between 1 and ``a_g``.

    Parameters
    ----------
    sizes : sequence of int
        Super-category sizes; ``a_t = sum(sizes)``.
    a_g : int
        Attributes per game instance, ``1 <= a_g <= a_t``.

    Returns
    -------
    Fraction
    """
    _check_int("a_g", a_g, 1)
    return Fraction(a_g) / expected_supercategories(sizes, a_g)


def _group(a_g: int, a_t: int, sizes: Sequence[int] | None) -> tuple[int, list[int]]:
    """Validate a group description; return the effective ``a_g`` and the sizes."""
    _check_int("a_t", a_t, 1)
    _check_int("a_g", a_g, 1)
    sz = [1] * a_t if sizes is None else _check_sizes(sizes)
    if sum(sz) != a_t:
        raise ValueError(f"super-category sizes sum to {sum(sz)}, but a_t is {a_t}")
    return min(a_g, a_t), sz


def _check_real(name: str, value: float, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < 0 or (positive and v == 0):
        bound = "> 0" if positive else ">= 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    return v


def _rate_per_cm(
    players: float, labels: float, a_g: int, a_t: int, sizes: Sequence[int] | None
) -> float:
    """``p · a_g / (d · l · a_t)``: eq. 1's rate per label divided by ``c_m``."""
    eff, sz = _group(a_g, a_t, sizes)
    return _capacity_over_difficulty(tuple(sz), eff) * players / labels


@lru_cache(maxsize=256)
def _capacity_over_difficulty(sizes: tuple[int, ...], a_g: int) -> float:
    """``a_g / (d · a_t)`` = ``E[s_g] / a_t``, cached per group shape."""
    return float(expected_supercategories(sizes, a_g) / sum(sizes))


def expected_match_rate(
    c_m: float,
    players: float,
    labels: float,
    a_g: int,
    a_t: int,
    sizes: Sequence[int] | None = None,
) -> float:
    """Expected matches per second for one label, ``m / t`` of eq. 1.

    Parameters
    ----------
    c_m : float
        Matching constant, s⁻¹, ``>= 0`` (e.g. :data:`PAPER_CM`).
    players : float
        Active players ``p >= 0`` (may be a time average, hence float).
    labels : float
        Active labels ``l > 0`` in the group (the label asked about included).
    a_g : int
        Attributes per game instance (``min(a_g, a_t)`` is used).
    a_t : int
        Attributes in the group.
    sizes : sequence of int, optional
        Super-category sizes summing to ``a_t``; default: no super-categories
        (``d = 1``).

    Returns
    -------
    float
        Matches per second per label; multiply by ``labels`` for the whole group.

    Raises
    ------
    ValueError
        If ``labels <= 0``, ``players < 0``, ``c_m < 0`` or the group is inconsistent.
    """
    cm = _check_real("c_m", c_m)
    p = _check_real("players", players)
    lab = _check_real("labels", labels, positive=True)
    return cm * _rate_per_cm(p, lab, a_g, a_t, sizes)


def expected_matches(
    c_m: float,
    players: float,
    labels: float,
    a_g: int,
    a_t: int,
    t: float,
    sizes: Sequence[int] | None = None,
) -> float:
    """Expected matches ``m`` for one label after ``t`` seconds (eq. 1).

    Parameters are those of :func:`expected_match_rate`, plus ``t`` (seconds, >= 0).

    Returns
    -------
    float
    """
    return expected_match_rate(c_m, players, labels, a_g, a_t, sizes) * _check_real("t", t)


def eta_seconds(
    matches_needed: int,
    c_m: float,
    players: float,
    labels: float,
    a_g: int,
    a_t: int,
    sizes: Sequence[int] | None = None,
) -> float | None:
    """Predicted seconds until a label receives ``matches_needed`` more matches.

    ``matches_needed / (m / t)`` with the rate of :func:`expected_match_rate` at the
    current numbers of players and active labels. (Use
    :func:`crowdplatform.quality.majority.matches_needed` to get ``matches_needed``
    from the label's counts and thresholds.)

    Parameters
    ----------
    matches_needed : int
        Further matches required, ``>= 0``.
    c_m, players, labels, a_g, a_t, sizes
        As for :func:`expected_match_rate`, except that ``labels`` may be 0.

    Returns
    -------
    float or None
        ``0.0`` if nothing is needed; ``None`` when no prediction is possible:
        nobody is playing (``players == 0``), no label is active (``labels == 0``)
        or ``c_m == 0``.
    """
    need = _check_int("matches_needed", matches_needed, 0)
    cm = _check_real("c_m", c_m)
    p = _check_real("players", players)
    lab = _check_real("labels", labels)
    _group(a_g, a_t, sizes)  # validate even when the answer is trivial
    if need == 0:
        return 0.0
    if p == 0 or lab == 0 or cm == 0:
        return None
    return need / expected_match_rate(cm, p, lab, a_g, a_t, sizes)


@dataclass(frozen=True)
class Window:
    """An observed stretch of play, for calibrating ``c_m``.

    Attributes
    ----------
    matches : int
        Matches received during the window by the ``tracked`` labels together.
    players : float
        Active players ``p`` (average over the window).
    labels : float
        Active labels ``l`` in the group (average over the window), ``> 0``.
    duration : float
        Length ``t`` of the window, seconds.
    a_g : int
        Attributes per game instance.
    a_t : int
        Attributes in the group.
    sizes : tuple of int, optional
        Super-category sizes (default: none, ``d = 1``).
    tracked : float, optional
        How many labels' matches ``matches`` counts; default ``labels`` (all active
        labels). Use 1 when the window follows a single label.
    """

    matches: int
    players: float
    labels: float
    duration: float
    a_g: int
    a_t: int
    sizes: tuple[int, ...] | None = None
    tracked: float | None = None

    def __post_init__(self) -> None:
        _check_int("matches", self.matches, 0)
        _check_real("players", self.players)
        _check_real("labels", self.labels, positive=True)
        _check_real("duration", self.duration)
        _group(self.a_g, self.a_t, self.sizes)
        if self.tracked is not None:
            _check_real("tracked", self.tracked, positive=True)

    @property
    def exposure(self) -> float:
        """Expected matches per unit ``c_m``: ``tracked · p · a_g · t / (d · l · a_t)``."""
        tracked = self.labels if self.tracked is None else self.tracked
        per_label = _rate_per_cm(self.players, self.labels, self.a_g, self.a_t, self.sizes)
        return tracked * per_label * self.duration


class CmEstimate(NamedTuple):
    """Estimate of the matching constant.

    Attributes
    ----------
    c_m : float
        Estimate, s⁻¹ (``Σ matches / Σ exposure``).
    se : float
        Standard error of the estimate (Poisson, dispersion-inflated; see module doc).
    sd : float or None
        Sample standard deviation of the per-window estimates (comparable with the
        paper's 0.00408); ``None`` with fewer than two windows with exposure.
    windows : int
        Windows with positive exposure used.
    matches : int
        Matches in those windows.
    exposure : float
        Their total exposure, s (matches per unit of ``c_m``).
    """

    c_m: float
    se: float
    sd: float | None
    windows: int
    matches: int
    exposure: float


def estimate_cm(windows: Iterable[Window], *, min_matches: int = 1) -> CmEstimate | None:
    """Estimate ``c_m`` from observed windows (Poisson MLE, the ratio estimator).

    Parameters
    ----------
    windows : iterable of Window
        Observations; windows with zero exposure (nobody playing, or zero duration)
        carry no information and are skipped.
    min_matches : int, default 1
        Fewest matches in total for an estimate; below that the function returns
        ``None`` so the caller keeps its previous value (or :data:`PAPER_CM`).

    Returns
    -------
    CmEstimate or None
        ``None`` when there is no exposure or fewer than ``min_matches`` matches.
    """
    _check_int("min_matches", min_matches, 0)
    counts: list[int] = []
    exposures: list[float] = []
    for w in windows:
        e = w.exposure
        if e > 0:
            counts.append(w.matches)
            exposures.append(e)
    total_e = math.fsum(exposures)
    total_n = sum(counts)
    if total_e <= 0 or total_n < min_matches:
        return None
    c_hat = total_n / total_e
    n = len(counts)
    se = math.sqrt(c_hat / total_e)
    sd: float | None = None
    if n >= 2:
        if c_hat > 0:
            pearson = math.fsum(
                (k - c_hat * e) ** 2 / (c_hat * e) for k, e in zip(counts, exposures, strict=True)
            )
            dispersion = pearson / (n - 1)
            se *= math.sqrt(max(dispersion, 1.0))
        ratios = [k / e for k, e in zip(counts, exposures, strict=True)]
        mean = math.fsum(ratios) / n
        sd = math.sqrt(math.fsum((r - mean) ** 2 for r in ratios) / (n - 1))
    return CmEstimate(c_hat, se, sd, n, total_n, total_e)
