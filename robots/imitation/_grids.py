"""Private helpers shared by the imitation modules: grid validation and log-space maths."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from crowdplatform.core.grid import COLOURS, N_CELLS, N_COLOURS, SIDE
from crowdplatform.core.grid import MAX_PER_COLOUR as MAX_BLOCKS_PER_COLOUR

__all__ = ["COLOURS", "MAX_BLOCKS_PER_COLOUR", "N_CELLS", "N_COLOURS", "SIDE"]

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


def as_grids(grids: Any) -> IntArray:
    """Validate demonstrations and return them as an ``(N, 81)`` int64 array.

    Parameters
    ----------
    grids : array-like of shape (N, 81), (81,), (N, 9, 9) or (9, 9)
        Row-major 9 x 9 grids, 0 empty, 1 red, 2 yellow, 3 green, 4 blue. A single grid
        is promoted to a batch of one.

    Returns
    -------
    ndarray of shape (N, 81), int64

    Raises
    ------
    ValueError
        On any other shape, non-integral values or a cell code outside 0..4.
    """
    arr = np.asarray(grids)
    if arr.dtype == object or not (
        np.issubdtype(arr.dtype, np.integer)
        or np.issubdtype(arr.dtype, np.floating)
        or arr.dtype == np.bool_
    ):
        raise ValueError("grids must be numeric cell codes 0..4")
    if arr.shape in ((N_CELLS,), (SIDE, SIDE)):
        arr = arr.reshape(1, N_CELLS)
    elif arr.ndim == 3 and arr.shape[1:] == (SIDE, SIDE):
        arr = arr.reshape(arr.shape[0], N_CELLS)
    elif not (arr.ndim == 2 and arr.shape[1] == N_CELLS):
        raise ValueError(f"grids must have shape (N, {N_CELLS}) or (N, 9, 9), got {arr.shape}")
    if np.issubdtype(arr.dtype, np.floating) and not np.all(np.equal(np.mod(arr, 1), 0)):
        raise ValueError("grids must hold integral cell codes 0..4")
    out = arr.astype(np.int64)
    if out.size and (out.min() < 0 or out.max() > N_COLOURS):
        raise ValueError("cell codes must lie in 0..4 (0 empty, 1 red, 2 yellow, 3 green, 4 blue)")
    return out


def logsumexp(a: FloatArray, axis: int) -> FloatArray:
    """Numerically stable ``log(sum(exp(a), axis))``; all ``-inf`` slices give ``-inf``."""
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        out = np.log(np.sum(np.exp(a - m), axis=axis, keepdims=True)) + m
    squeezed: FloatArray = np.squeeze(out, axis=axis)
    return squeezed
