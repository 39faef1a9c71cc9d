"""Imitation as search (seed 000, section IV-C): score demonstrations, imitate the best.

The robot imitates ``x* = argmin_{x in X_c} score(x)`` over the demonstrations of the
inferred class c, with one of three scores (lower is better, all in [0, 1]):

* ``d(x) = w_n d_n(x) + w_b d_b(x)`` -- task difficulty (eq. 2, w_n = w_b = 0.5 here; the
  paper sets them empirically). ``d_n`` grows with the number of blocks (abutting blocks are
  hard to place), ``d_b`` with the blocks' closeness to the workspace boundary (inverse
  kinematics is less precise there); see :func:`difficulty`.
* ``sd(x) = 0.5 d(x) + 0.5 s(x)`` -- difficulty and crowd satisfaction (eq. 3); ``s`` is the
  mean crowd rating normalised to [0, 1] and reversed, so a well-liked model scores low.
* ``vd(x) = 0.25 d(x) + 0.75 v(x, z)`` -- difficulty and visual distance to the user's model
  z (eq. 4); ``v`` is :func:`visual_distance` normalised to [0, 1].

The search is exhaustive (the paper's ``|X_c| <= 100``); everything here is vectorised over
the candidates. For requests against a trained model version use
:class:`robots.imitation.pool.CandidatePool`: built once from the version's demonstrations,
it returns the same candidates and scores without re-validating the data, and finds the vd
argmin by branch and bound over bounding-box-aligned grids.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from robots.imitation._grids import (
    MAX_BLOCKS_PER_COLOUR,
    N_COLOURS,
    SIDE,
    FloatArray,
    IntArray,
    as_grids,
)

__all__ = [
    "MAX_BLOCKS",
    "SCORES",
    "SCORE_WEIGHTS",
    "Ranking",
    "boundary_closeness",
    "difficulty",
    "normalised_visual_distance",
    "rank",
    "visual_distance",
]

#: Most blocks a model can have: four colours, 15 blocks each.
MAX_BLOCKS = N_COLOURS * MAX_BLOCKS_PER_COLOUR
#: The three scores of seed 000, eq. 2-4.
SCORES = ("d", "sd", "vd")
#: Paper weights (w_d, w_s) of sd and (w_d, w_v) of vd.
SCORE_WEIGHTS = {"sd": (0.5, 0.5), "vd": (0.25, 0.75)}

_CENTRE = (SIDE - 1) / 2


def boundary_closeness() -> FloatArray:
    """Closeness of every cell to the workspace boundary, shape (81,), values in [0, 1].

    ``max(|r - 4|, |c - 4|) / 4``: 0 at the centre cell, 1 on the outermost ring (the
    Chebyshev distance from the centre of the square workspace, scaled).
    """
    r, c = np.divmod(np.arange(SIDE * SIDE), SIDE)
    out: FloatArray = np.maximum(np.abs(r - _CENTRE), np.abs(c - _CENTRE)) / _CENTRE
    return out


def difficulty(grids: Any, *, w_n: float = 0.5, w_b: float = 0.5) -> FloatArray:
    """Task difficulty ``d = w_n d_n + w_b d_b`` of each model (seed 000, eq. 2).

    Parameters
    ----------
    grids : array-like of int, shape (N, 81)
        Candidate models (0 empty, 1..4 colours).
    w_n, w_b : float, default=0.5
        Non-negative weights of the block-count and boundary terms; with ``w_n + w_b = 1``
        (the default) d lies in [0, 1].

    Returns
    -------
    d : ndarray of float, shape (N,)
        ``d_n = n_blocks / 60`` (60 = 4 colours x 15 blocks, the most a model can have,
        capped at 1) and ``d_b`` = mean over the model's blocks of
        :func:`boundary_closeness` (0 for an empty grid).
    """
    if w_n < 0 or w_b < 0:
        raise ValueError("difficulty weights must be non-negative")
    filled = (as_grids(grids) > 0).astype(np.float64)
    n_blocks = filled.sum(axis=1)
    d_n = np.minimum(n_blocks / MAX_BLOCKS, 1.0)
    d_b = (filled @ boundary_closeness()) / np.maximum(n_blocks, 1.0)
    out: FloatArray = w_n * d_n + w_b * d_b
    return out


def _onehot_colours(g: IntArray) -> FloatArray:
    """(..., 81) codes -> (..., 4 * 81) indicators of colours 1..4."""
    colours = np.arange(1, N_COLOURS + 1)
    onehot = g[..., None, :] == colours.reshape(-1, 1)
    out: FloatArray = onehot.reshape(*g.shape[:-1], N_COLOURS * g.shape[-1]).astype(np.float64)
    return out


def visual_distance(grids: Any, z: Any) -> IntArray:
    """Fewest differing cells between each model and z over every translation.

    x is slid over z on an unbounded canvas (every offset dx, dy in -8..8, so no block
    ever falls off); a cell differs when its colours differ, an empty cell against a block
    included. For an offset, ``differing = n_x + n_z - overlap - same``, where overlap
    counts cells filled in both and same those filled in both with one colour. Offsets
    without any overlap give ``n_x + n_z``.

    Parameters
    ----------
    grids : array-like of int, shape (N, 81)
        Candidate models.
    z : array-like of int, shape (81,)
        The user's model.

    Returns
    -------
    v : ndarray of int64, shape (N,)
        Symmetric (``v(x, z) == v(z, x)``) and invariant to translating x or z inside the
        grid.
    """
    x = as_grids(grids)
    zz = as_grids(z)
    if zz.shape[0] != 1:
        raise ValueError("z must be a single grid of 81 cells")
    pad = SIDE - 1
    canvas = np.pad(zz[0].reshape(SIDE, SIDE), pad)  # z in the middle of a 25 x 25 canvas
    windows = sliding_window_view(canvas, (SIDE, SIDE)).reshape(-1, SIDE * SIDE)  # (289, 81)
    overlap = (x > 0).astype(np.float64) @ (windows > 0).astype(np.float64).T  # (N, 289)
    same = _onehot_colours(x) @ _onehot_colours(windows).T
    n_x = (x > 0).sum(axis=1)[:, None]
    n_z = int((zz > 0).sum())
    diff = n_x + n_z - np.rint(overlap + same).astype(np.int64)
    out: IntArray = diff.min(axis=1)
    return out


def normalised_visual_distance(grids: Any, z: Any) -> FloatArray:
    """:func:`visual_distance` divided by ``n_x + n_z``, in [0, 1] (0 if both are empty).

    ``n_x + n_z`` is the distance when nothing matches; 0 means x equals z up to a
    translation.
    """
    x = as_grids(grids)
    total = (x > 0).sum(axis=1) + int((as_grids(z) > 0).sum())
    out: FloatArray = visual_distance(x, z) / np.maximum(total, 1)
    return out


class Ranking(NamedTuple):
    """Result of :func:`rank`.

    Attributes
    ----------
    order : ndarray of int64, shape (N,)
        Candidate indices, best (lowest score) first; ties keep the input order.
    scores : ndarray of float, shape (N,)
        The score of each candidate, in input order (``scores[order]`` is ascending).
    """

    order: IntArray
    scores: FloatArray


def rank(
    grids: Any,
    score: str,
    z: Any = None,
    satisfaction: Any = None,
    *,
    w_n: float = 0.5,
    w_b: float = 0.5,
    satisfaction_range: tuple[float, float] = (1.0, 5.0),
) -> Ranking:
    """Rank candidate models by one of the paper's scores; lower is better.

    Parameters
    ----------
    grids : array-like of int, shape (N, 81)
        Candidates (the demonstrations of the inferred class).
    score : {"d", "sd", "vd"}
        ``d``: :func:`difficulty`; ``sd = 0.5 d + 0.5 s`` with
        ``s = 1 - (sat - lo) / (hi - lo)`` (clipped to [0, 1]); ``vd = 0.25 d + 0.75 v``
        with ``v`` = :func:`normalised_visual_distance` to z.
    z : array-like of int, shape (81,), optional
        The user's model; required for ``"vd"``.
    satisfaction : array-like of float, shape (N,), optional
        Mean crowd rating of each candidate; required for ``"sd"``.
    w_n, w_b : float, default=0.5
        Weights inside the difficulty term, see :func:`difficulty`.
    satisfaction_range : (float, float), default=(1.0, 5.0)
        Rating scale ``(lo, hi)``: the paper's 1 (poor) .. 5 (excellent) Likert scale.

    Returns
    -------
    Ranking
        ``order`` (best first) and ``scores`` (input order); ``grids[order[0]]`` is x*.

    Raises
    ------
    ValueError
        For an unknown score, a missing or mis-shaped z or satisfaction, or non-finite
        ratings.
    """
    if score not in SCORES:
        raise ValueError(f"score must be one of {SCORES}, got {score!r}")
    x = as_grids(grids)
    d = difficulty(x, w_n=w_n, w_b=w_b)
    if score == "d":
        values = d
    elif score == "sd":
        if satisfaction is None:
            raise ValueError('score "sd" needs satisfaction (one mean rating per candidate)')
        sat = np.asarray(satisfaction, dtype=np.float64)
        if sat.shape != (x.shape[0],) or not np.all(np.isfinite(sat)):
            raise ValueError(f"satisfaction must be {x.shape[0]} finite ratings")
        lo, hi = satisfaction_range
        if not hi > lo:
            raise ValueError("satisfaction_range must be (lo, hi) with hi > lo")
        s = 1.0 - np.clip((sat - lo) / (hi - lo), 0.0, 1.0)
        w_d, w_s = SCORE_WEIGHTS["sd"]
        values = w_d * d + w_s * s
    else:
        if z is None:
            raise ValueError('score "vd" needs z, the user\'s model (81 cells)')
        w_d, w_v = SCORE_WEIGHTS["vd"]
        values = w_d * d + w_v * normalised_visual_distance(x, z)
    order = np.argsort(values, kind="stable").astype(np.int64)
    return Ranking(order=order, scores=values)
