"""Per-model-version candidate pool: imitation as search (seed 000, IV-C) at request time.

:mod:`robots.imitation.search` scores whatever grids it is given; a request that first has
to load and validate every demonstration of the serving model pays for that on every call.
A :class:`CandidatePool` is built once, when a goal model version is trained, from the same
demonstrations, and stored with the version (:meth:`CandidatePool.to_bytes`, an
``np.savez_compressed`` archive without pickles). A request then needs the pool (loaded
once per process and version) and a satisfaction vector aligned to the pool's rows, and
:meth:`CandidatePool.query` returns the three candidates (argmin of d, sd and vd over the
demonstrations of a class) with the same scores, bit for bit, as
:func:`robots.imitation.search.rank` on the same rows.

What is precomputed
-------------------
* the grids as ``uint8``, their class and part-name ids and keys (one UTF-8 blob);
* each grid's difficulty d and block count (``d`` and ``n_x`` of the scores);
* the translation tables of the visual distance: every grid moved to the top-left corner of
  its bounding box (``canonical``) and the box's height and width (``extent``). v is
  invariant to translation, so v(x, z) = v(canonical x, canonical z); the offsets that can
  make x and z overlap are then only those between the boxes (at most
  ``(H + h_z - 1) x (W + w_z - 1)`` for the class's largest box H x W instead of 17 x 17),
  and only the H x W corner cells of each grid take part.

Cost of a query
---------------
Looking up the class's rows is a dict access; d, sd and the block counts are gathers over
the class's rows; vd is one float32 matrix product per chunk of rows,
``(rows, 4 H W) @ (4 H W, offsets)``: for each row and offset the number of cells filled
in both plus those of the same colour, whose maximum over the offsets gives
``v = n_x + n_z - max``. Nothing depends on the size of the pool beyond the rows of the
asked class (the ranking itself).
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

from robots.imitation._grids import N_CELLS, N_COLOURS, SIDE, FloatArray, IntArray, as_grids
from robots.imitation.features import grids_uint8
from robots.imitation.search import SCORE_WEIGHTS, SCORES, difficulty

__all__ = [
    "POOL_FORMAT",
    "POOL_FORMAT_VERSION",
    "Candidate",
    "CandidatePool",
    "PoolAnswer",
    "UnknownClassError",
    "canonical_grids",
    "normalise_class_name",
]

#: ``format`` entry of a serialised pool.
POOL_FORMAT = "crowdplatform.imitation.CandidatePool"
#: Bumped whenever the archive layout changes.
POOL_FORMAT_VERSION = 1
#: Rows per matrix product in the vd search.
_VD_ROWS = 4096
#: Rows scored first in the vd search (lowest lower bound), to find a good bound.
_VD_FIRST = 256
#: Rows sharing a bounding box that get a matrix product of their own.
_GROUP_ROWS = 256

Uint8Array = NDArray[np.uint8]
StrArray = NDArray[np.str_]

_blas: Any = None  # threadpoolctl controller, made on first use (None: not installed)


def _one_blas_thread() -> contextlib.AbstractContextManager[Any]:
    """Run BLAS single-threaded inside the block (if threadpoolctl is installed).

    The vd products are small: OpenBLAS's threads cost more to wake than they save (up to
    100 x slower on a busy 2-core machine for a few hundred rows), and a web worker should
    not take every core for one request anyway.
    """
    global _blas
    if _blas is None:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:  # pragma: no cover - optional dependency
            _blas = False
        else:
            _blas = ThreadpoolController()
    if _blas is False:
        return contextlib.nullcontext()
    limited: contextlib.AbstractContextManager[Any] = _blas.limit(limits=1, user_api="blas")
    return limited


# code 0..4 -> indicator of colours 1..4 (float32, for the vd product)
_ONEHOT = np.eye(N_COLOURS + 1, dtype=np.float32)[:, 1:]
_COLOUR_CODES = np.arange(1, N_COLOURS + 1, dtype=np.uint8)


def _vd_scores(d: FloatArray, v: IntArray, n_x: IntArray, z: IntArray) -> FloatArray:
    """vd = w_d d + w_v v / (n_x + n_z), in exactly the operations of ``search.rank``."""
    w_d, w_v = SCORE_WEIGHTS["vd"]
    total = n_x + int(np.count_nonzero(z))
    out: FloatArray = w_d * d + w_v * (v / np.maximum(total, 1))
    return out


class UnknownClassError(LookupError):
    """The pool holds no demonstration of the asked class."""


class Candidate(NamedTuple):
    """The demonstration chosen by one score.

    Attributes
    ----------
    score : str
        ``"d"``, ``"sd"`` or ``"vd"``: the score this candidate minimises.
    row : int
        Its row in the pool (index into the satisfaction vector, :attr:`CandidatePool.keys`).
    key : str
        The demonstration's key.
    grid : list of 81 int
        The demonstration as stored (not translated).
    class_name : str
    part_names : tuple of 4 str
        Red, yellow, green, blue part names (``""`` for an unused colour).
    scores : dict
        ``{"d": float, "sd": float, "vd": float}``: all three scores of this candidate.
    difficulty : float
        d.
    satisfaction : float
        Its entry of the satisfaction vector (the neutral value if none was given).
    visual_distance : int
        v(x, z): fewest differing cells over all translations.
    """

    score: str
    row: int
    key: str
    grid: list[int]
    class_name: str
    part_names: tuple[str, ...]
    scores: dict[str, float]
    difficulty: float
    satisfaction: float
    visual_distance: int


class PoolAnswer(NamedTuple):
    """Result of :meth:`CandidatePool.query`.

    Attributes
    ----------
    class_name : str
        The class asked for.
    rows : ndarray of int64, shape (n_c,)
        Pool rows of the class, ascending (the search space X_c).
    candidates : list of Candidate
        One per score, in :data:`robots.imitation.search.SCORES` order (d, sd, vd).
    """

    class_name: str
    rows: IntArray
    candidates: list[Candidate]


def normalise_class_name(name: str) -> str:
    """Class names match case-insensitively, ignoring surrounding spaces."""
    return name.strip().casefold()


def canonical_grids(grids: Any) -> tuple[Uint8Array, Uint8Array]:
    """Move every grid's blocks to the top-left corner of its bounding box.

    Parameters
    ----------
    grids : array-like of int, shape (N, 81)

    Returns
    -------
    canonical : ndarray of uint8, shape (N, 81)
        The grid translated so that its top row and its leftmost column with a block are
        row 0 and column 0 (an empty grid stays empty).
    extent : ndarray of uint8, shape (N, 2)
        Height and width of the bounding box (0, 0 for an empty grid).
    """
    g = grids_uint8(grids)
    if g.shape[0] > _CANONICAL_CHUNK:  # bounded temporaries (int64 indices per cell)
        parts = [
            _canonical_chunk(g[i : i + _CANONICAL_CHUNK])
            for i in range(0, g.shape[0], _CANONICAL_CHUNK)
        ]
        return (
            np.concatenate([c for c, _ in parts]),
            np.concatenate([e for _, e in parts]),
        )
    return _canonical_chunk(g)


_CANONICAL_CHUNK = 8192


def _canonical_chunk(g: Uint8Array) -> tuple[Uint8Array, Uint8Array]:
    n = g.shape[0]
    filled: NDArray[np.bool_] = g.reshape(n, SIDE, SIDE) > 0
    rows_any: NDArray[np.bool_] = np.any(filled, axis=2)
    cols_any: NDArray[np.bool_] = np.any(filled, axis=1)
    nonempty = np.any(rows_any, axis=1)
    top = np.argmax(rows_any, axis=1)
    left = np.argmax(cols_any, axis=1)
    height = np.where(nonempty, SIDE - np.argmax(rows_any[:, ::-1], axis=1) - top, 0)
    width = np.where(nonempty, SIDE - np.argmax(cols_any[:, ::-1], axis=1) - left, 0)
    steps = np.arange(SIDE)
    src_r = steps[None, :] + top[:, None]  # (N, 9)
    src_c = steps[None, :] + left[:, None]
    inside = (src_r < SIDE)[:, :, None] & (src_c < SIDE)[:, None, :]
    index = np.minimum(src_r, SIDE - 1)[:, :, None] * SIDE + np.minimum(src_c, SIDE - 1)[:, None, :]
    canonical = np.take_along_axis(g, index.reshape(n, N_CELLS), axis=1)
    canonical *= inside.reshape(n, N_CELLS)
    extent = np.stack([height, width], axis=1).astype(np.uint8)
    return canonical, extent


def _offset_table(z_box: Uint8Array, height: int, width: int) -> NDArray[np.float32]:
    """Per offset, what each (cell, colour) of an x in an H x W corner box earns.

    ``table[(r * W + c) * 4 + k, o]`` = [z' filled at (r, c)] + [z' has colour k + 1 there],
    for z' the user's model moved by offset o; offsets run over every relative position
    of the H x W box and z's own box that overlaps. Shape ``(4 H W, (H + h - 1) (W + w - 1))``.
    """
    h, w = z_box.shape
    canvas = np.pad(z_box, ((height - 1, height - 1), (width - 1, width - 1)))
    windows = sliding_window_view(canvas, (height, width))
    windows = windows.reshape(-1, height * width)  # (offsets, H W)
    earns = (windows[:, :, None] == _COLOUR_CODES).astype(np.float32)
    earns += (windows > 0)[:, :, None]
    return np.ascontiguousarray(earns.reshape(windows.shape[0], -1).T)


class CandidatePool:
    """The demonstrations of one goal model version, ready for imitation as search.

    Build with :meth:`build` (at training time) or :meth:`from_bytes` (a stored pool);
    query with :meth:`query`. Read-only after construction; safe to share between threads.

    Attributes
    ----------
    grids : ndarray of uint8, shape (N, 81)
    canonical : ndarray of uint8, shape (N, 81)
        See :func:`canonical_grids`.
    extent : ndarray of uint8, shape (N, 2)
    n_blocks : ndarray of int64, shape (N,)
    colour_counts : ndarray of int64, shape (N, 4)
        Blocks of each colour (for the lower bound of v).
    difficulty : ndarray of float, shape (N,)
        :func:`robots.imitation.search.difficulty` with weights ``w_n``, ``w_b``.
    class_names : ndarray of str, shape (C,)
        Sorted distinct class names; ``class_ids`` (N,) index into it.
    part_names : list of 4 ndarrays of str
        Sorted distinct part names per colour; ``part_ids`` (N, 4) index into them.
    w_n, w_b : float
        Weights of the difficulty terms.
    """

    def __init__(self, arrays: Mapping[str, Any]) -> None:
        try:
            self.grids: Uint8Array = np.ascontiguousarray(arrays["grids"], dtype=np.uint8)
            self.canonical: Uint8Array = np.ascontiguousarray(arrays["canonical"], np.uint8)
            self.extent: Uint8Array = np.asarray(arrays["extent"], dtype=np.uint8)
            self.n_blocks: IntArray = np.asarray(arrays["n_blocks"], dtype=np.int64)
            self.colour_counts: IntArray = np.asarray(arrays["colour_counts"], dtype=np.int64)
            self.difficulty: FloatArray = np.asarray(arrays["difficulty"], dtype=np.float64)
            self.class_names: StrArray = np.asarray(arrays["class_names"], dtype=str)
            self.class_ids: IntArray = np.asarray(arrays["class_ids"], dtype=np.int64)
            self.part_names: list[StrArray] = [
                np.asarray(arrays[f"part_names_{k}"], dtype=str) for k in range(N_COLOURS)
            ]
            self.part_ids: IntArray = np.asarray(arrays["part_ids"], dtype=np.int64)
            self._key_bytes: Uint8Array = np.asarray(arrays["key_bytes"], dtype=np.uint8)
            self._key_offsets: IntArray = np.asarray(arrays["key_offsets"], dtype=np.int64)
            self.w_n, self.w_b = (float(v) for v in np.asarray(arrays["weights"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"malformed candidate pool: {exc}") from exc
        self._check()
        self._keys: tuple[str, ...] | None = None
        self._index: dict[str, int] | None = None
        # class name (normalised) -> ascending rows, and the largest box of those rows
        order = np.argsort(self.class_ids, kind="stable")
        bounds = np.cumsum(np.bincount(self.class_ids, minlength=len(self.class_names)))
        groups: dict[str, list[IntArray]] = {}
        splits = np.split(order, bounds[:-1]) if len(self.class_names) else []
        for cid, rows in enumerate(splits):
            groups.setdefault(normalise_class_name(str(self.class_names[cid])), []).append(rows)
        self._rows: dict[str, IntArray] = {
            name: np.sort(np.concatenate(parts)).astype(np.int64) for name, parts in groups.items()
        }
        self._box: dict[str, tuple[int, int]] = {
            name: (int(self.extent[rows, 0].max()), int(self.extent[rows, 1].max()))
            for name, rows in self._rows.items()
            if rows.size
        }

    # ----------------------------------------------------------------- building
    @classmethod
    def build(
        cls,
        keys: Sequence[str],
        grids: Any,
        classes: Any,
        parts: Any = None,
        *,
        w_n: float = 0.5,
        w_b: float = 0.5,
    ) -> CandidatePool:
        """Precompute a pool from labelled demonstrations (once per model version).

        Parameters
        ----------
        keys : sequence of str, length N
            Distinct demonstration keys (e.g. the build answers' ids).
        grids : array-like of int, shape (N, 81)
        classes : array-like of str, shape (N,)
        parts : array-like of str, shape (N, 4), optional
            Part names per colour; all ``""`` if not given.
        w_n, w_b : float, default=0.5
            Difficulty weights (see :func:`robots.imitation.search.difficulty`).

        Returns
        -------
        CandidatePool

        Raises
        ------
        ValueError
            For invalid grids, mis-shaped labels or repeated keys.
        """
        g = grids_uint8(grids)
        n = g.shape[0]
        key_list = [str(k) for k in keys]
        if len(key_list) != n:
            raise ValueError(f"need one key per grid: {len(key_list)} keys, {n} grids")
        if len(set(key_list)) != n:
            raise ValueError("demonstration keys must be distinct")
        y_c = np.asarray(classes, dtype=str).reshape(-1)
        if y_c.shape != (n,):
            raise ValueError(f"classes must have shape ({n},), got {y_c.shape}")
        y_p = np.full((n, N_COLOURS), "") if parts is None else np.asarray(parts, dtype=str)
        if y_p.shape != (n, N_COLOURS):
            raise ValueError(f"parts must have shape ({n}, {N_COLOURS}), got {y_p.shape}")
        class_names, class_ids = np.unique(y_c, return_inverse=True)
        arrays: dict[str, Any] = {"class_names": class_names, "class_ids": class_ids}
        part_ids = np.zeros((n, N_COLOURS), dtype=np.int64)
        for k in range(N_COLOURS):
            names, ids = np.unique(y_p[:, k], return_inverse=True)
            arrays[f"part_names_{k}"] = names
            part_ids[:, k] = ids.reshape(n)
        encoded = [k.encode("utf-8") for k in key_list]
        lengths = np.fromiter((len(b) for b in encoded), dtype=np.int64, count=n)
        canonical, extent = canonical_grids(g)
        d = np.zeros(n, dtype=np.float64)
        for s in range(0, n, 8192):  # bounded float64 temporaries
            d[s : s + 8192] = difficulty(g[s : s + 8192], w_n=w_n, w_b=w_b)
        arrays.update(
            grids=g,
            canonical=canonical,
            extent=extent,
            n_blocks=(g > 0).sum(axis=1),
            colour_counts=np.stack([(g == k).sum(axis=1) for k in _COLOUR_CODES], axis=1),
            difficulty=d,
            part_ids=part_ids,
            key_bytes=np.frombuffer(b"".join(encoded), dtype=np.uint8),
            key_offsets=np.concatenate([[0], np.cumsum(lengths)]),
            weights=np.array([w_n, w_b], dtype=np.float64),
        )
        return cls(arrays)

    # ------------------------------------------------------------ serialisation
    def to_bytes(self, *, compress: bool = True) -> bytes:
        """The pool as an ``.npz`` archive (no pickles), e.g. for a database column.

        Returns
        -------
        bytes
            :meth:`from_bytes` restores a pool that answers every query identically.
        """
        arrays: dict[str, Any] = {
            "format": np.array(POOL_FORMAT),
            "format_version": np.array(POOL_FORMAT_VERSION),
            "grids": self.grids,
            "canonical": self.canonical,
            "extent": self.extent,
            "n_blocks": self.n_blocks.astype(np.uint8),
            "colour_counts": self.colour_counts.astype(np.uint8),
            "difficulty": self.difficulty,
            "class_names": self.class_names,
            "class_ids": self.class_ids.astype(np.int32),
            "part_ids": self.part_ids.astype(np.int32),
            "key_bytes": self._key_bytes,
            "key_offsets": self._key_offsets,
            "weights": np.array([self.w_n, self.w_b]),
        }
        for k in range(N_COLOURS):
            arrays[f"part_names_{k}"] = self.part_names[k]
        buffer = io.BytesIO()
        (np.savez_compressed if compress else np.savez)(buffer, **arrays)
        return buffer.getvalue()

    @classmethod
    def from_bytes(cls, data: bytes) -> CandidatePool:
        """Load a pool written by :meth:`to_bytes`.

        Raises
        ------
        ValueError
            If ``data`` is not such an archive (wrong format, version or shapes).
        """
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as archive:
                arrays = {name: archive[name] for name in archive.files}
        except (OSError, ValueError, EOFError) as exc:
            raise ValueError(f"not a candidate pool archive: {exc}") from exc
        fmt = str(arrays.get("format", ""))
        version = arrays.get("format_version")
        if fmt != POOL_FORMAT or version is None or int(version) != POOL_FORMAT_VERSION:
            raise ValueError(f"not a {POOL_FORMAT} version {POOL_FORMAT_VERSION} archive")
        return cls(arrays)

    def _check(self) -> None:
        n = self.grids.shape[0]
        shapes_ok = (
            self.grids.shape == (n, N_CELLS)
            and self.canonical.shape == (n, N_CELLS)
            and self.extent.shape == (n, 2)
            and self.n_blocks.shape == (n,)
            and self.colour_counts.shape == (n, N_COLOURS)
            and self.difficulty.shape == (n,)
            and self.class_ids.shape == (n,)
            and self.part_ids.shape == (n, N_COLOURS)
            and self._key_offsets.shape == (n + 1,)
            and self.class_names.ndim == 1
        )
        ok = shapes_ok and (
            n == 0
            or (
                int(self.class_ids.min()) >= 0
                and int(self.class_ids.max()) < self.class_names.shape[0]
                and all(
                    int(self.part_ids[:, k].max()) < self.part_names[k].shape[0]
                    and int(self.part_ids[:, k].min()) >= 0
                    for k in range(N_COLOURS)
                )
                and int(self._key_offsets[-1]) == self._key_bytes.shape[0]
                and bool(np.all(np.diff(self._key_offsets) >= 0))
                and int(self.grids.max()) <= N_COLOURS
            )
        )
        if not ok:
            raise ValueError("candidate pool arrays have inconsistent shapes or ids")

    # ------------------------------------------------------------------ lookups
    def __len__(self) -> int:
        return int(self.grids.shape[0])

    def __repr__(self) -> str:
        return f"CandidatePool({len(self)} demonstrations, {len(self.class_names)} classes)"

    def key(self, row: int) -> str:
        """Key of pool row ``row``."""
        start, stop = self._key_offsets[row], self._key_offsets[row + 1]
        return bytes(self._key_bytes[start:stop]).decode("utf-8")

    @property
    def keys(self) -> tuple[str, ...]:
        """All keys in row order (decoded on first use)."""
        if self._keys is None:
            blob = self._key_bytes.tobytes()
            offsets = self._key_offsets.tolist()
            self._keys = tuple(
                blob[a:b].decode("utf-8") for a, b in zip(offsets[:-1], offsets[1:], strict=True)
            )
        return self._keys

    def index_of(self, keys: Iterable[str]) -> IntArray:
        """Pool rows of ``keys`` (-1 for a key not in the pool)."""
        if self._index is None:
            self._index = {k: i for i, k in enumerate(self.keys)}
        index = self._index
        return np.fromiter((index.get(str(k), -1) for k in keys), dtype=np.int64)

    def align(self, values: Mapping[str, float], default: float) -> FloatArray:
        """A vector over the pool rows from ``{key: value}``; ``default`` for the others.

        For instance the mean crowd rating of every rated demonstration, unrated ones
        neutral: the ``satisfaction`` argument of :meth:`query`.
        """
        out = np.full(len(self), float(default))
        if values:
            rows = self.index_of(values.keys())
            vals = np.fromiter((float(v) for v in values.values()), dtype=np.float64)
            known = rows >= 0
            out[rows[known]] = vals[known]
        return out

    def rows_of(self, class_name: str) -> IntArray:
        """Ascending pool rows of ``class_name`` (case-insensitive, trimmed); may be empty."""
        return self._rows.get(normalise_class_name(class_name), np.zeros(0, dtype=np.int64))

    # -------------------------------------------------------------------- query
    def _v_of(self, row: int | np.integer[Any], z: IntArray) -> int:
        return int(self.visual_distance(np.array([row]), z[0])[0])

    def _vd_search(self, rows: IntArray, z: IntArray, d: FloatArray) -> tuple[FloatArray, IntArray]:
        """vd of the rows that can be its argmin, ``inf`` elsewhere; v (-1 if not computed).

        Branch and bound, exact: ``lb = max(n_x, n_z) - sum_k min(n_xk, n_zk)`` never exceeds
        v (at most min(n_x, n_z) cells overlap and at most the colour-wise minima agree), and
        the vd formula is monotone in v, also in floating point. The rows with the lowest
        bound are scored first; afterwards only rows whose bound does not exceed the best
        score found can equal or beat it, so all others are skipped.
        """
        zc, z_extent = canonical_grids(z)
        z_counts = np.array([np.count_nonzero(z == k) for k in _COLOUR_CODES], dtype=np.int64)
        n_x = self.n_blocks[rows]
        n_z = int(z_counts.sum())
        lower = np.maximum(n_x, n_z) - np.minimum(self.colour_counts[rows], z_counts).sum(axis=1)
        bound = _vd_scores(d, lower, n_x, z)
        v = np.full(rows.shape[0], -1, dtype=np.int64)
        first = np.argsort(bound, kind="stable")[:_VD_FIRST]
        v[first] = self._visual_distance(rows[first], zc[0], z_extent[0])
        best = float(np.min(_vd_scores(d[first], v[first], n_x[first], z)))
        todo = np.flatnonzero((bound <= best) & (v < 0))
        v[todo] = self._visual_distance(rows[todo], zc[0], z_extent[0])
        done = v >= 0
        vd = np.full(rows.shape[0], np.inf)
        vd[done] = _vd_scores(d[done], v[done], n_x[done], z)
        return vd, v

    def visual_distance(self, rows: Any, z: Any) -> IntArray:
        """v(x, z) of the pool rows ``rows``, equal to :func:`~.search.visual_distance`.

        Parameters
        ----------
        rows : array-like of int, shape (n,)
        z : array-like of int, shape (81,)

        Returns
        -------
        ndarray of int64, shape (n,)
        """
        zc, z_extent = canonical_grids(z)
        if zc.shape[0] != 1:
            raise ValueError("z must be a single grid of 81 cells")
        with _one_blas_thread():
            return self._visual_distance(np.asarray(rows, dtype=np.int64), zc[0], z_extent[0])

    def _visual_distance(self, rows: IntArray, zc: Uint8Array, z_extent: Uint8Array) -> IntArray:
        """Exact v, rows grouped by bounding box so each product uses the smallest box.

        Boxes shared by at least :data:`_GROUP_ROWS` of the rows get a product of their own;
        the remaining rows share one with their largest box.
        """
        n_z = int(np.count_nonzero(zc))
        out: IntArray = self.n_blocks[rows] + n_z  # no overlap possible: v = n_x + n_z
        if n_z == 0 or rows.size == 0:
            return out
        ext = self.extent[rows].astype(np.int64)
        box_id = ext[:, 0] * (SIDE + 1) + ext[:, 1]
        ids, inverse, counts = np.unique(box_id, return_inverse=True, return_counts=True)
        inverse = inverse.reshape(-1)
        own = counts >= _GROUP_ROWS
        group = np.where(own[inverse], inverse, ids.shape[0])  # small boxes share group "last"
        order = np.argsort(group, kind="stable")
        bounds = np.cumsum(np.bincount(group, minlength=ids.shape[0] + 1))[:-1]
        z_box = zc.reshape(SIDE, SIDE)[: int(z_extent[0]), : int(z_extent[1])]
        for members in np.split(order, bounds):
            if members.size == 0:
                continue
            height, width = int(ext[members, 0].max()), int(ext[members, 1].max())
            if height == 0:
                continue  # empty grids: n_x + n_z already
            out[members] -= self._matched(rows[members], z_box, (height, width))
        return out

    def _matched(self, rows: IntArray, z_box: Uint8Array, box: tuple[int, int]) -> IntArray:
        """max over offsets of (cells filled in both + cells of the same colour)."""
        height, width = box
        table = _offset_table(z_box, height, width)
        best = np.empty(rows.shape[0], dtype=np.float32)
        for start in range(0, rows.shape[0], _VD_ROWS):
            chunk = rows[start : start + _VD_ROWS]
            corner = self.canonical[chunk].reshape(-1, SIDE, SIDE)[:, :height, :width]
            x = _ONEHOT[corner].reshape(chunk.shape[0], -1)  # (m, 4 H W)
            np.max(x @ table, axis=1, out=best[start : start + chunk.shape[0]])
        matched: IntArray = np.rint(best).astype(np.int64)  # exact: small integers
        return matched

    def query(
        self,
        grid: Any,
        class_name: str,
        satisfaction: Any = None,
        *,
        satisfaction_range: tuple[float, float] = (1.0, 5.0),
    ) -> PoolAnswer:
        """The three candidates (argmin of d, sd and vd) among the class's demonstrations.

        Parameters
        ----------
        grid : array-like of int, shape (81,) or (9, 9)
            The user's model z.
        class_name : str
            The goal class (matched case-insensitively, ignoring surrounding spaces).
        satisfaction : array-like of float, shape (N,), optional
            Crowd satisfaction of every pool row (:meth:`align` builds it from
            ``{key: rating}``); only the class's rows are read and must be finite. Default:
            every row neutral, the middle of ``satisfaction_range``.
        satisfaction_range : (float, float), default=(1.0, 5.0)
            ``(lo, hi)`` of the ratings, as in :func:`robots.imitation.search.rank`.

        Returns
        -------
        PoolAnswer
            ``candidates[i]`` minimises ``SCORES[i]``; ties go to the lowest pool row. The
            scores are those of ``rank(grids[rows], score, z, satisfaction[rows])``.

        Raises
        ------
        UnknownClassError
            If no demonstration has that class.
        ValueError
            For a bad grid, satisfaction vector or range.
        """
        z = as_grids(grid)
        if z.shape[0] != 1:
            raise ValueError("grid must be a single grid of 81 cells")
        rows = self.rows_of(class_name)
        if rows.size == 0:
            raise UnknownClassError(
                f"no demonstrations of class {class_name!r}; known classes: "
                f"{', '.join(self.class_names.tolist()) or 'none'}"
            )
        lo, hi = (float(v) for v in satisfaction_range)
        if not hi > lo:
            raise ValueError("satisfaction_range must be (lo, hi) with hi > lo")
        if satisfaction is None:
            sat = np.full(rows.shape[0], (lo + hi) / 2)
        else:
            full = np.asarray(satisfaction, dtype=np.float64)
            if full.shape != (len(self),):
                raise ValueError(f"satisfaction must have one value per pool row ({len(self)})")
            sat = full[rows]
            if not np.all(np.isfinite(sat)):
                raise ValueError("satisfaction of the class's demonstrations must be finite")

        d = self.difficulty[rows]
        w_d, w_s = SCORE_WEIGHTS["sd"]
        sd = w_d * d + w_s * (1.0 - np.clip((sat - lo) / (hi - lo), 0.0, 1.0))
        with _one_blas_thread():
            vd, v = self._vd_search(rows, z, d)
        values = {"d": d, "sd": sd, "vd": vd}
        for i in {int(np.argmin(d)), int(np.argmin(sd))}:  # their vd is reported too
            if v[i] < 0:
                v[i] = self._v_of(rows[i], z)
                vd[i] = _vd_scores(d[i : i + 1], v[i : i + 1], self.n_blocks[rows[i : i + 1]], z)[0]
        candidates = []
        for score in SCORES:
            i = int(np.argmin(values[score]))  # first of equal minima, like a stable sort
            row = int(rows[i])
            candidates.append(
                Candidate(
                    score=score,
                    row=row,
                    key=self.key(row),
                    grid=self.grids[row].astype(np.int64).tolist(),
                    class_name=str(self.class_names[self.class_ids[row]]),
                    part_names=tuple(
                        str(self.part_names[k][self.part_ids[row, k]]) for k in range(N_COLOURS)
                    ),
                    scores={s: float(values[s][i]) for s in SCORES},
                    difficulty=float(d[i]),
                    satisfaction=float(sat[i]),
                    visual_distance=int(v[i]),
                )
            )
        return PoolAnswer(class_name=class_name, rows=rows, candidates=candidates)
