"""Who gets the next answers: dynamic overlap for HITs, weighted request scheduling.

Dynamic overlap
---------------
A HIT gets one more assignment at a time until its aggregate is confident, up to the
campaign's ``max_assignments`` (then it is flagged for review instead):

* **categorical** (:func:`categorical_overlap`): more while the label posterior of the
  winner (Dawid–Skene, or :func:`crowdplatform.quality.posterior.decide`) is below
  ``target`` -- Toloka's "dynamic overlap";
* **ratings** (:func:`ratings_overlap`): more while the confidence interval of the mean
  rating of any rated object is wider than ``max_width``. The interval is Student's t,
  ``mean ± t_{n-1} · s / √n``, with the sample standard deviation floored at
  ``min_sd`` (default 0.5, half a step of a 1..5 scale) so that two identical ratings
  do not look certain. The number of further answers it asks for is the smallest ``m``
  with ``2 t_{n+m-1} s / √(n+m) <= max_width`` at the current ``s``.

Request scheduling
------------------
Seed 001 §2.1: the server "randomly selects one or more active label requests" per
game. A fixed order (closest to acceptance first) gives every player the same top
requests, so contested requests hold both slots in every game and others starve. Here
requests are drawn **at random, weighted by need**, without replacement
(:func:`sample_requests`), which is successive sampling: the first request with
probability ``w_i / Σ w``, the next among the rest likewise. It is drawn with the
Efraimidis–Spirakis keys ``log(u_i) / w_i`` (the ``k`` largest), one vectorised step.

* :func:`request_weights`: ``w = (1 + short)^a · (1 + age / age_scale) · (1 + fit_bonus ·
  fit)``, where ``short`` are the matches (players) still needed, ``age`` the request's
  age in seconds and ``fit`` in [0, 1] how well its hints fit the game's attributes
  (1 without hints). A request that needs nothing gets weight 0 (never drawn).
* :func:`inclusion_probabilities`: ``π_i`` = P(request ``i`` is among the ``k`` drawn),
  exact up to quadrature error (about 1e-12): with exponential clocks ``T_j ~ Exp(w_j)`` the
  draw order is the order of the ``T_j``, so ``π_i = ∫ w_i e^{-w_i t} P(fewer than k
  others before t) dt``, the inner probability a Poisson-binomial tail computed by a
  prefix/suffix recursion and the integral by the trapezoid rule on a log grid.
* :func:`effective_labels`: ``k / π_i``, the ``l`` to put into the matching-rate model
  (:func:`tilegame.matching_rate.eta_seconds`) so the ETA assumes the scheduler's own
  draw: with equal weights it is exactly ``l``, the uniform ``1/l`` of seed 001.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
from scipy import stats

__all__ = [
    "OverlapDecision",
    "categorical_overlap",
    "effective_labels",
    "inclusion_probabilities",
    "ratings_overlap",
    "request_weights",
    "sample_requests",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

Reason = Literal["confident", "uncertain", "capped", "too_few"]


@dataclass(frozen=True)
class OverlapDecision:
    """Whether a task needs more answers.

    Attributes
    ----------
    more : bool
        Give the task another assignment.
    extra : int
        How many further answers are expected to be needed (0 when ``more`` is False).
    reason : {"confident", "uncertain", "capped", "too_few"}
        ``capped``: not confident but at ``max_assignments`` -- flag it for review.
    confidence : float
        The winner's posterior (categorical) or the widest interval (ratings).
    """

    more: bool
    extra: int
    reason: Reason
    confidence: float

    @property
    def review(self) -> bool:
        """Not confident and out of assignments: a requester (or supervisor) decides."""
        return self.reason == "capped"


def _check_caps(answers: int, max_assignments: int, min_answers: int) -> None:
    for name, value in (
        ("answers", answers),
        ("max_assignments", max_assignments),
        ("min_answers", min_answers),
    ):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
    if max_assignments < 1:
        raise ValueError("max_assignments must be >= 1")


def categorical_overlap(
    posterior: Sequence[float] | FloatArray,
    answers: int,
    *,
    target: float = 0.95,
    max_assignments: int = 5,
    min_answers: int = 1,
) -> OverlapDecision:
    """More answers for a categorical task while its posterior is below ``target``.

    Parameters
    ----------
    posterior : sequence of float
        The task's label posterior (sums to 1).
    answers : int
        Answers it has.
    target : float, default 0.95
        Posterior of the winner that ends the task.
    max_assignments : int, default 5
        The campaign's cap.
    min_answers : int, default 1
        Answers always collected first.

    Returns
    -------
    OverlapDecision
    """
    _check_caps(answers, max_assignments, min_answers)
    if not 0 < target <= 1:
        raise ValueError(f"target must be in (0, 1], got {target!r}")
    post = np.asarray(posterior, dtype=np.float64)
    best = float(post.max()) if post.size else 0.0
    if answers < min(min_answers, max_assignments):
        return OverlapDecision(True, min_answers - answers, "too_few", best)
    if best >= target:
        return OverlapDecision(False, 0, "confident", best)
    if answers >= max_assignments:
        return OverlapDecision(False, 0, "capped", best)
    return OverlapDecision(True, 1, "uncertain", best)


def _width(n: int, sd: float, level: float) -> float:
    if n < 2:
        return math.inf
    t = float(stats.t.ppf(0.5 + level / 2, n - 1))
    return 2.0 * t * sd / math.sqrt(n)


def ratings_overlap(
    ratings: Sequence[Sequence[float]] | FloatArray,
    *,
    max_width: float = 1.0,
    level: float = 0.95,
    min_sd: float = 0.5,
    max_assignments: int = 5,
    min_answers: int = 2,
) -> OverlapDecision:
    """More answers for a rating task while a mean rating's interval is too wide.

    Parameters
    ----------
    ratings : array_like of shape (n_answers, n_objects)
        One row per answer (e.g. ten models rated 1..5); a 1-D input is one object.
    max_width : float, default 1.0
        Widest acceptable interval (``upper - lower``) of every object's mean rating.
    level : float, default 0.95
        Confidence level of the t interval.
    min_sd : float, default 0.5
        Floor of the standard deviation (module doc).
    max_assignments : int, default 5
    min_answers : int, default 2

    Returns
    -------
    OverlapDecision
        ``confidence`` is the widest interval.
    """
    arr = np.asarray(ratings, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise ValueError("ratings must be (n_answers, n_objects)")
    n = arr.shape[0]
    _check_caps(n, max_assignments, min_answers)
    if not max_width > 0 or not 0 < level < 1 or min_sd < 0:
        raise ValueError("need max_width > 0, 0 < level < 1 and min_sd >= 0")
    if n < max(min_answers, 2) and n < max_assignments:
        return OverlapDecision(True, max(min_answers, 2) - n, "too_few", math.inf)
    sd = max(float(arr.std(axis=0, ddof=1).max()) if n > 1 else 0.0, min_sd)
    width = _width(n, sd, level)
    if width <= max_width:
        return OverlapDecision(False, 0, "confident", width)
    if n >= max_assignments:
        return OverlapDecision(False, 0, "capped", width)
    extra = 1
    while n + extra < max_assignments and _width(n + extra, sd, level) > max_width:
        extra += 1
    return OverlapDecision(True, extra, "uncertain", width)


# --- request scheduling ---------------------------------------------------------------


def request_weights(
    short: Sequence[float] | FloatArray,
    age_seconds: Sequence[float] | FloatArray | None = None,
    fit: Sequence[float] | FloatArray | None = None,
    *,
    short_power: float = 1.0,
    age_scale: float = 600.0,
    fit_bonus: float = 1.0,
) -> FloatArray:
    """Need of each open request, the weight of its draw.

    Parameters
    ----------
    short : array_like of shape (l,)
        Matches (distinct players) still needed; ``<= 0`` means none: weight 0.
    age_seconds : array_like of shape (l,), optional
        Age of each request; older ones are drawn more often (default all 0).
    fit : array_like of shape (l,), optional
        Hint fit in [0, 1] (share of the request's hints among the game's attributes;
        1 without hints); default all 1.
    short_power, age_scale, fit_bonus : float
        ``w = (1 + short)^short_power · (1 + age / age_scale) · (1 + fit_bonus · fit)``.

    Returns
    -------
    ndarray of shape (l,)
    """
    s = np.asarray(short, dtype=np.float64)
    age = np.zeros_like(s) if age_seconds is None else np.asarray(age_seconds, dtype=np.float64)
    f = np.ones_like(s) if fit is None else np.asarray(fit, dtype=np.float64)
    if age.shape != s.shape or f.shape != s.shape or s.ndim != 1:
        raise ValueError("short, age_seconds and fit must be 1-D of the same length")
    if (age < 0).any() or (f < 0).any() or (f > 1).any() or not age_scale > 0:
        raise ValueError("need age_seconds >= 0, fit in [0, 1] and age_scale > 0")
    need = np.maximum(s, 0.0)
    w = (1.0 + need) ** short_power * (1.0 + age / age_scale) * (1.0 + fit_bonus * f)
    out: FloatArray = np.where(need > 0, w, 0.0)
    return out


def _weights(weights: Sequence[float] | FloatArray) -> FloatArray:
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 1 or not np.isfinite(w).all() or (w < 0).any():
        raise ValueError("weights must be finite, >= 0, one per request")
    return w


def sample_requests(
    weights: Sequence[float] | FloatArray,
    k: int,
    rng: np.random.Generator | int | None = None,
) -> IntArray:
    """Draw ``k`` requests at random, weighted, without replacement.

    Parameters
    ----------
    weights : array_like of shape (l,)
        Weights ``>= 0``; weight 0 is never drawn.
    k : int
        Slots in the game.
    rng : numpy Generator or seed, optional

    Returns
    -------
    ndarray of int
        Indices of the drawn requests in draw order, ``min(k, #positive)`` of them.
    """
    w = _weights(weights)
    if isinstance(k, bool) or not isinstance(k, int) or k < 0:
        raise ValueError(f"k must be an integer >= 0, got {k!r}")
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    positive = np.flatnonzero(w > 0)
    take = min(k, positive.size)
    if take == 0:
        return np.zeros(0, dtype=np.intp)
    keys = np.log(gen.random(positive.size)) / w[positive]  # Efraimidis–Spirakis
    top = np.argpartition(-keys, take - 1)[:take] if take < positive.size else np.arange(take)
    order = top[np.argsort(-keys[top], kind="stable")]
    out: IntArray = positive[order].astype(np.intp)
    return out


def inclusion_probabilities(
    weights: Sequence[float] | FloatArray, k: int, *, nodes: int = 1200
) -> FloatArray:
    """P(request ``i`` is among the ``k`` drawn by :func:`sample_requests`).

    Parameters
    ----------
    weights : array_like of shape (l,)
    k : int
    nodes : int, default 1200
        Quadrature nodes (the error falls fast; 1200 give about 1e-12).

    Returns
    -------
    ndarray of shape (l,)
        Sums to ``min(k, #positive)``; 0 for weight 0; 1 for everyone when ``k`` is at
        least the number of positive weights; ``k / l`` for equal weights.
    """
    w = _weights(weights)
    if isinstance(k, bool) or not isinstance(k, int) or k < 0:
        raise ValueError(f"k must be an integer >= 0, got {k!r}")
    out = np.zeros_like(w)
    positive = np.flatnonzero(w > 0)
    n = positive.size
    if k == 0 or n == 0:
        return out
    if k >= n:
        out[positive] = 1.0
        return out
    wp = w[positive]
    if np.all(wp == wp[0]):
        out[positive] = k / n
        return out
    # log-spaced times from well before the first to well after the last clock
    z = np.linspace(math.log(1e-13 / wp.max()), math.log(60.0 / wp.min()), nodes)
    t = np.exp(z)
    arrived = -np.expm1(-np.outer(t, wp))  # (nodes, n): P(T_j < t)
    # prefix[j][:, c] = P(c of the first j clocks before t), c < k; same for suffixes
    prefix = np.zeros((n + 1, nodes, k))
    prefix[0, :, 0] = 1.0
    for j in range(n):
        p = arrived[:, j : j + 1]
        prefix[j + 1] = prefix[j] * (1 - p)
        prefix[j + 1, :, 1:] += prefix[j, :, :-1] * p
    suffix = np.zeros((n + 1, nodes, k))
    suffix[n, :, 0] = 1.0
    for j in range(n - 1, -1, -1):
        p = arrived[:, j : j + 1]
        suffix[j] = suffix[j + 1] * (1 - p)
        suffix[j, :, 1:] += suffix[j + 1, :, :-1] * p
    # fewer than k others before t: Σ_{a + b < k} prefix[i][a] · suffix[i + 1][b]
    cum_suffix = np.cumsum(suffix, axis=2)  # P(<= b of the later ones)
    fewer = np.einsum("jna,jna->jn", prefix[:n], cum_suffix[1:, :, ::-1])
    density = wp[:, None] * np.exp(-np.outer(wp, t)) * t[None, :]  # in z: dt = t dz
    integrand = density * fewer
    probs = np.trapezoid(integrand, z, axis=1)
    out[positive] = np.clip(probs, 0.0, 1.0)
    return out


def effective_labels(inclusion: Sequence[float] | FloatArray, k: int) -> FloatArray:
    """``k / π_i``: the number of active labels ``l`` the matching-rate model should use.

    Parameters
    ----------
    inclusion : array_like of shape (l,)
        :func:`inclusion_probabilities`.
    k : int
        Requests per game.

    Returns
    -------
    ndarray of shape (l,)
        ``inf`` for a request that is never drawn (no ETA).
    """
    pi = np.asarray(inclusion, dtype=np.float64)
    with np.errstate(divide="ignore"):
        out: FloatArray = np.where(pi > 0, k / np.where(pi > 0, pi, 1.0), np.inf)
    return out
