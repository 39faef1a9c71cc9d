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

Two representations
-------------------
* dense, :func:`extract_features`: ``(N, 4, 529)`` ``uint8`` counts (every count is at most
  81, so ``uint8`` is exact; 2116 bytes per grid instead of 16928 as ``int64``);
* sparse, :func:`feature_indices`: per grid and colour the feature index of each of the
  ``64 + 49 = 113`` windows plus the colour's cell count. The dense row is
  ``bincount(indices, minlength=529)`` with the cell count added at index 0; the goal model
  trains from this form without ever building the dense array.

Both are computed in chunks of rows, so the temporaries stay in cache and the memory on top
of the result is bounded whatever N is.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.imitation._grids import N_CELLS, N_COLOURS, SIDE, as_grids

#: Window sizes of the shape detectors.
WINDOW_SIZES = (1, 2, 3)
#: Offset of the first feature of each window size in a colour's feature vector.
WINDOW_OFFSETS = {1: 0, 2: 1, 3: 17}
#: Features per colour (M in seed 000).
N_FEATURES = 1 + 2**4 + 2**9
#: Windows per colour and grid: 8 x 8 of size 2 and 7 x 7 of size 3.
N_WINDOWS = (SIDE - 1) ** 2 + (SIDE - 2) ** 2
#: Rows per chunk: small enough that a chunk's temporaries stay in the CPU cache.
CHUNK_ROWS = 256

__all__ = [
    "CHUNK_ROWS",
    "N_FEATURES",
    "N_WINDOWS",
    "WINDOW_OFFSETS",
    "WINDOW_SIZES",
    "extract_features",
    "feature_indices",
    "feature_name",
    "grids_uint8",
]

Uint8Array = NDArray[np.uint8]
Uint16Array = NDArray[np.uint16]

_COLOUR_CODES = np.arange(1, N_COLOURS + 1, dtype=np.uint8).reshape(1, N_COLOURS, 1, 1)
_N2 = (SIDE - 1) ** 2


def grids_uint8(grids: Any) -> Uint8Array:
    """Validate grids (see :func:`robots.imitation._grids.as_grids`) as ``(N, 81)`` uint8.

    Integer arrays of the right shape are range-checked and converted in one pass; a
    C-contiguous ``uint8`` array is returned without a copy.
    """
    if isinstance(grids, np.ndarray) and np.issubdtype(grids.dtype, np.integer):
        shape = grids.shape
        if (grids.ndim == 2 and shape[1] == N_CELLS) or (
            grids.ndim == 3 and shape[1:] == (SIDE, SIDE)
        ):
            flat = grids.reshape(shape[0], N_CELLS)
        elif shape in ((N_CELLS,), (SIDE, SIDE)):
            flat = grids.reshape(1, N_CELLS)
        else:
            return as_grids(grids).astype(np.uint8)  # raises the shape error
        if flat.size and (int(flat.max()) > N_COLOURS or int(flat.min()) < 0):
            raise ValueError(
                "cell codes must lie in 0..4 (0 empty, 1 red, 2 yellow, 3 green, 4 blue)"
            )
        return np.ascontiguousarray(flat, dtype=np.uint8)  # no copy if already uint8
    return as_grids(grids).astype(np.uint8)


def _windows(g: Uint8Array) -> tuple[Uint8Array, Uint16Array]:
    """Cell counts ``(n, 4)`` and window feature indices ``(n, 4, 113)`` of uint8 grids.

    Separable codes: first the code of every n-wide row segment (bit j for column j), then n
    stacked segments (row i shifted by i * n bits); whole-array shifted adds only.
    """
    m = g.shape[0]
    onehot = (g.reshape(m, 1, SIDE, SIDE) == _COLOUR_CODES).view(np.uint8)  # (m, 4, 9, 9)
    out = np.empty((m, N_COLOURS, N_WINDOWS), dtype=np.uint16)
    rows2 = onehot[..., 0:8] + (onehot[..., 1:9] << 1)
    codes2 = out[:, :, :_N2].reshape(m, N_COLOURS, SIDE - 1, SIDE - 1)
    np.add(rows2[:, :, 0:8], rows2[:, :, 1:9] << 2, out=codes2, dtype=np.uint16)
    codes2 += WINDOW_OFFSETS[2]
    rows3 = (onehot[..., 0:7] + (onehot[..., 1:8] << 1) + (onehot[..., 2:9] << 2)).astype(np.uint16)
    codes3 = out[:, :, _N2:].reshape(m, N_COLOURS, SIDE - 2, SIDE - 2)
    np.add(rows3[:, :, 0:7], rows3[:, :, 1:8] << 3, out=codes3)
    codes3 += rows3[:, :, 2:9] << 6
    codes3 += WINDOW_OFFSETS[3]
    cells: Uint8Array = onehot.reshape(m, N_COLOURS, N_CELLS).sum(axis=2, dtype=np.uint8)
    return cells, out


def iter_windows(
    grids: Uint8Array, chunk_rows: int = CHUNK_ROWS
) -> Iterator[tuple[int, Uint8Array, Uint16Array]]:
    """Yield ``(start, cells, indices)`` for consecutive chunks of validated uint8 grids."""
    for start in range(0, grids.shape[0], chunk_rows):
        cells, indices = _windows(grids[start : start + chunk_rows])
        yield start, cells, indices


def feature_indices(grids: Any) -> tuple[Uint16Array, Uint8Array]:
    """The sparse form of the features: each window's feature index and the cell counts.

    Parameters
    ----------
    grids : array-like of int, shape (N, 81)
        Row-major 9 x 9 grids (also (81,), (N, 9, 9) or (9, 9)).

    Returns
    -------
    indices : ndarray of uint16, shape (N, 4, 113)
        ``indices[i, k, w]`` in 1..528: the feature (2 x 2 windows first, 64 of them, then
        the 49 3 x 3 windows, each row-major by position) that window w of colour k shows.
    cells : ndarray of uint8, shape (N, 4)
        Number of cells of each colour (feature 0).
    """
    g = grids_uint8(grids)
    indices = np.empty((g.shape[0], N_COLOURS, N_WINDOWS), dtype=np.uint16)
    cells = np.empty((g.shape[0], N_COLOURS), dtype=np.uint8)
    for start, c, idx in iter_windows(g):
        indices[start : start + idx.shape[0]] = idx
        cells[start : start + c.shape[0]] = c
    return indices, cells


def extract_features(grids: Any) -> Uint8Array:
    """Count the colour-wise 1 x 1, 2 x 2 and 3 x 3 shape detectors of each grid.

    Parameters
    ----------
    grids : array-like of int, shape (N, 81)
        Row-major 9 x 9 grids: 0 empty, 1 red, 2 yellow, 3 green, 4 blue. A single grid of
        shape (81,) and the shapes (N, 9, 9) / (9, 9) are accepted too.

    Returns
    -------
    features : ndarray of uint8, shape (N, 4, 529)
        ``features[i, k]`` is the feature vector f_k of colour k (0 red .. 3 blue) of grid
        i; see the module docstring for the layout. Counts never exceed 81, so ``uint8``
        is exact; cast before arithmetic that could overflow (sums are upcast by numpy).

    Raises
    ------
    ValueError
        If the grids have the wrong shape or hold a code outside 0..4.
    """
    g = grids_uint8(grids)
    n_grids = g.shape[0]
    out = np.empty((n_grids, N_COLOURS, N_FEATURES), dtype=np.uint8)
    width = N_COLOURS * N_FEATURES
    row_base = np.arange(CHUNK_ROWS * N_COLOURS, dtype=np.intp).reshape(CHUNK_ROWS, N_COLOURS, 1)
    row_base *= N_FEATURES
    flat = np.empty((CHUNK_ROWS, N_COLOURS, N_WINDOWS), dtype=np.intp)
    for start, cells, idx in iter_windows(g):
        m = idx.shape[0]
        np.add(idx, row_base[:m], out=flat[:m])
        counts = np.bincount(flat[:m].ravel(), minlength=m * width)
        block = out[start : start + m]
        block[...] = counts.reshape(m, N_COLOURS, N_FEATURES)
        block[:, :, 0] = cells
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
