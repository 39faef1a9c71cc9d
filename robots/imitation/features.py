"""Colour-wise sliding-window shape detectors (seed 000, section IV-B, "Feature Extraction").

For every colour k of the four block colours the demonstration x (a 9 x 9 grid) is turned
into ``M = 1 + 16 + 512 = 529`` counts:

* index 0: the 1 x 1 detector, i.e. the number of colour-k cells;
* index ``1 + p`` (p in 0..15): how many of the 8 x 8 = 64 positions of a 2 x 2 window
  inside the grid show exactly the binary pattern p of "cell is colour k";
* index ``17 + p`` (p in 0..511): the same for the 7 x 7 = 49 positions of a 3 x 3 window.

A window's pattern code is ``sum([cell(r, c) == k] * 2 ** (r * n + c))`` over the window's
rows r and columns c (0-based inside the window, row-major), so the top-left cell is bit 0.
Windows never leave the grid (no padding). Pattern 0 (no colour-k cell in the window) is
counted like any other, so for every colour the 2 x 2 counts sum to 64 and the 3 x 3 counts
to 49.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.imitation._grids import N_COLOURS, SIDE, IntArray, as_grids

#: Window sizes of the shape detectors.
WINDOW_SIZES = (1, 2, 3)
#: Offset of the first feature of each window size in a colour's feature vector.
WINDOW_OFFSETS = {1: 0, 2: 1, 3: 17}
#: Features per colour (M in seed 000).
N_FEATURES = 1 + 2**4 + 2**9

__all__ = ["N_FEATURES", "WINDOW_OFFSETS", "WINDOW_SIZES", "extract_features", "feature_name"]


def _pattern_codes(onehot: NDArray[np.uint16], n: int) -> NDArray[np.uint16]:
    """Pattern code of every n x n window, shape ``(N, 4, 10 - n, 10 - n)``.

    Separable: first the code of every n-wide row segment (bit j for column j), then n
    stacked segments (row i shifted by i * n bits). Each step is a whole-array shifted add;
    the only Python loops run over the n - 1 extra columns and rows of the window.
    """
    p = SIDE - n + 1
    rows = onehot[..., 0:p].copy()
    for j in range(1, n):
        rows += onehot[..., j : j + p] << j
    codes = rows[:, :, 0:p, :].copy()
    for i in range(1, n):
        codes += rows[:, :, i : i + p, :] << (i * n)
    return codes


def extract_features(grids: Any) -> IntArray:
    """Count the colour-wise 1 x 1, 2 x 2 and 3 x 3 shape detectors of each grid.

    Parameters
    ----------
    grids : array-like of int, shape (N, 81)
        Row-major 9 x 9 grids: 0 empty, 1 red, 2 yellow, 3 green, 4 blue. A single grid of
        shape (81,) and the shapes (N, 9, 9) / (9, 9) are accepted too.

    Returns
    -------
    features : ndarray of int64, shape (N, 4, 529)
        ``features[i, k]`` is the feature vector f_k of colour k (0 red .. 3 blue) of grid
        i; see the module docstring for the layout.

    Raises
    ------
    ValueError
        If the grids have the wrong shape or hold a code outside 0..4.
    """
    g = as_grids(grids).reshape(-1, SIDE, SIDE)
    n_grids = g.shape[0]
    colours = np.arange(1, N_COLOURS + 1, dtype=np.int64).reshape(1, N_COLOURS, 1, 1)
    onehot = (g[:, None, :, :] == colours).astype(np.uint16)  # (N, 4, 9, 9)
    # one flat histogram index per (grid, colour, window): row * 529 + feature index
    n_windows = [(SIDE - n + 1) ** 2 for n in (2, 3)]
    index = np.empty((n_grids, N_COLOURS, sum(n_windows)), dtype=np.intp)
    index[:, :, : n_windows[0]] = _pattern_codes(onehot, 2).reshape(n_grids, N_COLOURS, -1)
    index[:, :, : n_windows[0]] += WINDOW_OFFSETS[2]
    index[:, :, n_windows[0] :] = _pattern_codes(onehot, 3).reshape(n_grids, N_COLOURS, -1)
    index[:, :, n_windows[0] :] += WINDOW_OFFSETS[3]
    index += (np.arange(n_grids * N_COLOURS, dtype=np.intp) * N_FEATURES).reshape(
        n_grids, N_COLOURS, 1
    )
    counts = np.bincount(index.ravel(), minlength=n_grids * N_COLOURS * N_FEATURES)
    out = counts.reshape(n_grids, N_COLOURS, N_FEATURES).astype(np.int64, copy=False)
    out[:, :, 0] = onehot.sum(axis=(2, 3), dtype=np.int64)
    return out


def feature_name(index: int) -> str:
    """Human-readable name of feature ``index`` (0..528), e.g. ``"3x3:0b000111000"``.

    The bit string lists the window cells from the bottom-right (most significant) to the
    top-left (bit 0) cell.
    """
    if not 0 <= index < N_FEATURES:
        raise ValueError(f"feature index must lie in 0..{N_FEATURES - 1}")
    if index == 0:
        return "1x1"
    n = 2 if index < 17 else 3
    code = index - WINDOW_OFFSETS[n]
    return f"{n}x{n}:0b{code:0{n * n}b}"
