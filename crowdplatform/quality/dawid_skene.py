"""Dawid–Skene worker-skill estimation by expectation maximisation.

Dawid & Skene (1979), "Maximum likelihood estimation of observer error-rates using
the EM algorithm". Every worker ``w`` has a confusion matrix ``π_w[k, l]`` =
P(worker ``w`` answers ``l`` | the true class is ``k``); every item has a latent true
class drawn from the class prior. EM alternates

* **E-step**: posterior of each item's true class,
  ``T[i, k] ∝ prior[k] · Π_{answers (i, w, l)} π_w[k, l]``;
* **M-step**: ``prior[k] ∝ Σ_i T[i, k] + smoothing`` and
  ``π_w[k, l] ∝ Σ_{answers (i, w, l)} T[i, k] + smoothing``.

Choices (seed 002 §II-C asks for worker skill estimated from the answers; the details
are ours):

* Initialisation from the (soft) majority vote: ``T[i, k]`` = the share of item
  ``i``'s answers that say ``k``. This anchors the class labels (no label switching)
  and is Dawid and Skene's own initialisation.
* ``smoothing > 0`` is an additive (Dirichlet) pseudo-count on every confusion-matrix
  cell and on the prior, so a worker who never saw class ``k`` gets a uniform row and
  no probability is ever exactly 0. ``smoothing = 0`` is the unsmoothed estimate: a
  cell of an answer the worker gave is clipped below at ``1e-10`` before the rows are
  normalised, a label the worker never gave has probability 0, and the prior is the
  mean posterior (its log is taken of ``max(prior, 1e-10)``).
* Stopping, ``stopping="log_likelihood"`` (default): stop when the marginal
  log-likelihood per answer improves by less than ``tol``; the order is M, E, check.
  ``stopping="elbo"``: M-step from the initial posterior, then E, M, check the
  evidence lower bound per answer
  ``(Σ_answers Σ_k T[i, k] (log π_w[k, l] + log prior[k]) - Σ_i Σ_k T log T) / n``
  (the prior term counted once per answer, as crowd-kit does; ``T`` clipped below at
  ``1e-10`` in the entropy, answered items only) against ``tol``; the returned
  confusion matrices are then the M-step of the returned posterior.
  ``DawidSkene(smoothing=0, stopping="elbo", tol=1e-5)`` is the estimator of
  crowd-kit's ``DawidSkene`` (same initialisation, clipping, loss and stopping), which
  ``bench/bench_quality.py`` checks label for label.
* Known truths (gold HITs, honeypots) are clamped: their posterior is the one-hot of
  the known class after the initialisation and after every E-step, so they teach the
  confusion matrices without being re-estimated.
* Optional prior confusion counts per worker (from an earlier fit, or from gold) enter
  the first M-step only: added to the counts (``"addition"``) or replacing them for
  the workers that have one (``"assign"``).
* ``worker_accuracy_[w] = Σ_k class_prior_[k] · confusion_[w, k, k]``: the
  probability that the worker answers a random item correctly.
* Items with no answers get the class prior as their posterior (known ones: their
  truth); they do not enter the prior.

The hot path is a sparse-matrix formulation: the answers form an
``(n_items, n_workers · K)`` count matrix ``C`` (one column per worker and given
label), the E-step is ``C @ log π`` and the M-step ``Cᵀ @ T`` (scipy.sparse). ``C`` is
cut into blocks of ``BLOCK_ITEMS`` items and one sweep per iteration runs, block by
block, the E-step and at once that block's share of the next M-step, so the
``(items, K)`` temporaries stay in cache. Rows are normalised around their mean (a
cheap shift) rather than their maximum, with a fall-back for rows whose spread could
overflow. Small reductions avoid BLAS: a threaded BLAS call on blocks this small is
slow on a busy machine. No Python loop over answers, items or workers (only over
blocks). Answer encoding (:func:`encode_columns`) is vectorised too: integer ids in a
compact range in linear time, other orderable ids by one sort, mixed ids by a dict.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, Self

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

__all__ = ["CLIP", "DawidSkene", "encode_answers", "encode_columns"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
BoolArray = npt.NDArray[np.bool_]

#: Lower clip of probabilities in the unsmoothed estimate (``smoothing=0``).
CLIP: float = 1e-10

Stopping = Literal["log_likelihood", "elbo"]


# --- encoding ---------------------------------------------------------------------------


def _factorize_small_ints(arr: npt.NDArray[np.integer[Any]]) -> tuple[IntArray, list[Any]] | None:
    """Codes in order of first use for integers in a compact range, in O(n).

    ``None`` when the range is too wide for a lookup table (then sort instead). With
    few distinct values (workers, labels) the first uses are found in a short prefix.
    """
    n = arr.size
    low, high = int(arr.min()), int(arr.max())
    span = high - low + 1
    if span > 4 * n + 1024:
        return None
    shifted = np.subtract(arr, low, dtype=np.intp)
    if n > 1 and bool((shifted[1:] >= shifted[:-1]).all()):
        # sorted ids (the usual dump order): first use = sorted order
        starts = np.empty(n, dtype=bool)
        starts[0] = True
        np.not_equal(shifted[1:], shifted[:-1], out=starts[1:])
        codes = np.cumsum(starts, dtype=np.intp) - 1
        return codes, (shifted[starts] + low).tolist()
    prefix = min(n, 4096) if 8 * span <= n else n
    while True:
        head = shifted[:prefix]
        first = np.full(span, prefix, dtype=np.intp)
        np.minimum.at(first, head, np.arange(prefix, dtype=np.intp))
        is_first = np.zeros(prefix, dtype=bool)
        is_first[first[first < prefix]] = True
        values = head[is_first]  # in order of first use, without a sort
        rank = np.full(span, -1, dtype=np.intp)
        rank[values] = np.arange(values.size, dtype=np.intp)
        codes = rank[shifted]
        if prefix == n or int(codes.min()) >= 0:  # every value seen in the prefix
            return codes, (values + low).tolist()
        prefix = min(n, 16 * prefix)


def _object_array(values: list[Any]) -> npt.NDArray[Any]:
    out = np.empty(len(values), dtype=object)
    out[:] = values
    return out


def _factorize(column: Sequence[Any] | npt.NDArray[Any]) -> tuple[IntArray, list[Any]]:
    """Map ids to ``0..n-1`` in order of first appearance; return codes and the ids."""
    values: list[Any] | None = None
    if isinstance(column, np.ndarray):
        arr: npt.NDArray[Any] = column
    else:
        values = list(column)
        try:
            arr = np.asarray(values)
        except ValueError:  # ragged ids (tuples of different lengths)
            arr = _object_array(values)
    if arr.ndim != 1:  # ids that are tuples: keep them whole
        arr = _object_array(list(column) if values is None else values)
    if arr.size == 0:
        return np.zeros(0, dtype=np.intp), []
    kind = arr.dtype.kind
    if (
        kind in "US" and values is not None and not all(isinstance(v, str | bytes) for v in values)
    ):  # numpy turns [1, "1"] into ["1", "1"]
        kind = "O"
    if kind in "iu":
        fast = _factorize_small_ints(arr)
        if fast is not None:
            return fast
    if kind in "iufUSb":
        uniq, first, inverse = np.unique(arr, return_index=True, return_inverse=True)
        order = np.argsort(first, kind="stable")
        rank = np.empty(order.size, dtype=np.intp)
        rank[order] = np.arange(order.size, dtype=np.intp)
        return rank[inverse.ravel()], uniq[order].tolist()
    index: dict[Hashable, int] = {}  # mixed or unorderable ids: a dict, one pass
    source: list[Any] = arr.tolist() if values is None else values
    codes = np.fromiter(
        (index.setdefault(v, len(index)) for v in source), dtype=np.intp, count=len(source)
    )
    return codes, list(index)


def encode_columns(
    items: Sequence[Any] | npt.NDArray[Any],
    workers: Sequence[Any] | npt.NDArray[Any],
    labels: Sequence[Any] | npt.NDArray[Any],
    classes: Iterable[Hashable] | None = None,
) -> tuple[IntArray, list[Any], list[Any], list[Any]]:
    """Vectorised :func:`encode_answers` for answers given as three columns.

    Parameters
    ----------
    items, workers, labels : array_like of shape (n_answers,)
        Ids of any hashable type; numpy integer or string arrays are encoded without a
        Python loop (integers in a compact range in linear time).
    classes : iterable, optional
        As for :func:`encode_answers`.

    Returns
    -------
    triples : ndarray of shape (n_answers, 3), dtype intp
    items, workers, labels : list
        The ids behind each index, in order of first appearance (``labels``: the
        ``classes`` order when given).

    Raises
    ------
    ValueError
        If the columns differ in length or a label is not in ``classes``.
    """
    cols = [c if isinstance(c, np.ndarray) else list(c) for c in (items, workers, labels)]
    sizes = {len(c) for c in cols}
    if len(sizes) != 1:
        raise ValueError(f"items, workers and labels differ in length: {sorted(sizes)}")
    item_codes, item_ids = _factorize(cols[0])
    worker_codes, worker_ids = _factorize(cols[1])
    label_codes, used = _factorize(cols[2])
    if classes is None:
        label_ids = used
    else:
        label_ids = []
        position: dict[Hashable, int] = {}
        for c in classes:
            if c not in position:
                position[c] = len(label_ids)
                label_ids.append(c)
        missing = [u for u in used if u not in position]
        if missing:
            raise ValueError(f"label {missing[0]!r} is not one of the classes")
        remap = np.asarray([position[u] for u in used], dtype=np.intp)
        label_codes = remap[label_codes] if remap.size else label_codes
    columns = np.empty((3, item_codes.shape[0]), dtype=np.intp)  # column-major triples
    columns[0] = item_codes
    columns[1] = worker_codes
    columns[2] = label_codes
    return columns.T, item_ids, worker_ids, label_ids


def encode_answers(
    answers: Iterable[tuple[Hashable, Hashable, Hashable]],
    classes: Iterable[Hashable] | None = None,
) -> tuple[IntArray, list[Hashable], list[Hashable], list[Hashable]]:
    """Turn ``(item, worker, label)`` triples of any hashable ids into index arrays.

    Parameters
    ----------
    answers : iterable of (item, worker, label)
        One triple per answer, e.g. database ids and attribute names.
    classes : iterable, optional
        The full set of labels in the order wanted for the class axis (lets a class
        nobody chose still have a column). Default: labels in order of first use.

    Returns
    -------
    triples : ndarray of shape (n_answers, 3), dtype intp
        Columns item index, worker index, label index -- the input of
        :meth:`DawidSkene.fit`.
    items, workers, labels : list
        The ids behind each index (``items[i]`` is the id of item index ``i``).

    Raises
    ------
    ValueError
        If a label is not in ``classes``.
    """
    rows = list(answers)
    if not rows:
        triples, _, _, label_ids = encode_columns([], [], [], classes)
        return triples, [], [], label_ids
    items, workers, labels = zip(*rows, strict=True)
    return encode_columns(list(items), list(workers), list(labels), classes)


# --- the estimator ----------------------------------------------------------------------


def _as_known(known: npt.ArrayLike | Mapping[int, int] | None, n_i: int, n_k: int) -> IntArray:
    """Known class per item (``-1`` = unknown), validated."""
    out = np.full(n_i, -1, dtype=np.intp)
    if known is None:
        return out
    if isinstance(known, Mapping):
        keys = np.fromiter((int(k) for k in known), dtype=np.intp, count=len(known))
        vals = np.fromiter((int(v) for v in known.values()), dtype=np.intp, count=len(known))
        if keys.size and (keys.min() < 0 or keys.max() >= n_i):
            raise ValueError("known_labels names an item index outside the data")
        out[keys] = vals
    else:
        arr = np.asarray(known)
        if arr.ndim != 1 or arr.shape[0] != n_i or not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"known_labels must be integers of shape ({n_i},), got {arr.shape}")
        out[:] = arr
    if ((out < -1) | (out >= n_k)).any():
        raise ValueError(f"known labels must be -1 (unknown) or in [0, {n_k})")
    return out


def _count_matrix(items: IntArray, columns: IntArray, n_rows: int, n_cols: int) -> Any:
    """CSR ``(n_rows, n_cols)`` matrix counting each ``(item, column)`` pair.

    Built by scipy's linear-time COO -> CSR conversion. Duplicate pairs (a worker
    giving the same label twice) are left as separate entries instead of being summed
    (which would sort every row): a sparse product adds them up all the same.
    """
    data = np.ones(items.shape[0])
    coo = sp.coo_matrix((data, (items, columns)), shape=(n_rows, n_cols))
    coo.has_canonical_format = True  # skip the sort-and-sum of duplicates in tocsr
    return coo.tocsr()


def _row_sum(a: FloatArray) -> FloatArray:
    """Row sums of an ``(n, K)`` array for small ``K``, column by column.

    Faster than ``a.sum(axis=1)`` for a short last axis, and no BLAS call: a threaded
    BLAS product on blocks this small loses badly on a busy machine.
    """
    out: FloatArray = a[:, 0].copy()
    for k in range(1, a.shape[1]):
        out += a[:, k]
    return out


def _dot(u: FloatArray, v: FloatArray) -> float:
    """``u · v`` without BLAS (see :func:`_row_sum`)."""
    out: float = float(np.einsum("i,i->", u, v))
    return out


#: Items per block of the E-step sweep: a block's ``(items, K)`` arrays stay in cache.
BLOCK_ITEMS: int = 1 << 14


@dataclass
class _Sweep:
    """What one pass over the answers returns (the posterior is written in place)."""

    raw: FloatArray  # Cᵀ @ T, (n_workers·K, K): the M-step counts
    totals: FloatArray  # Σ over answered items of T, (K,)
    log_lik: float
    entropy: float


class _Data:
    """The answers as a CSR count matrix ``C`` cut into blocks of items.

    ``C[i, w·K + l]`` = how many times worker ``w`` gave label ``l`` for item ``i``. A
    sweep runs the E-step block by block and, while the block's posterior is in cache,
    adds its ``Cᵀ @ T`` to the M-step counts.
    """

    def __init__(
        self,
        items: IntArray,
        columns: IntArray,
        known: IntArray,
        n_items: int,
        n_cols: int,
        n_k: int,
    ) -> None:
        self.n_k = n_k
        self.n_cols = n_cols
        counts = _count_matrix(items, columns, n_items, n_cols)
        per_item = np.diff(counts.indptr)
        self.answered_f: FloatArray = (per_item > 0).astype(np.float64)
        self.n_answered = int(np.count_nonzero(per_item))
        self.blocks: list[tuple[int, int, Any, IntArray, IntArray]] = []
        for a in range(0, n_items, BLOCK_ITEMS):
            b = min(a + BLOCK_ITEMS, n_items)
            p0, p1 = int(counts.indptr[a]), int(counts.indptr[b])
            block = sp.csr_matrix(
                (counts.data[p0:p1], counts.indices[p0:p1], counts.indptr[a : b + 1] - p0),
                shape=(b - a, n_cols),
            )
            local = known[a:b]
            ix = np.flatnonzero(local >= 0)
            self.blocks.append((a, b, block, ix, local[ix]))
        self.post: FloatArray = np.empty((n_items, n_k))
        # the initial posterior: soft majority vote (C summed over workers)
        self.to_labels = np.tile(np.eye(n_k), (n_cols // n_k, 1))

    def _clamp(self, post: FloatArray, ix: IntArray, cls: IntArray) -> None:
        if ix.size:
            post[ix] = 0.0
            post[ix, cls] = 1.0

    def initial(self) -> _Sweep:
        """Soft majority vote as the posterior; its M-step counts."""
        raw = np.zeros((self.n_cols, self.n_k))
        totals = np.zeros(self.n_k)
        for a, b, block, ix, cls in self.blocks:
            votes = np.asarray(block @ self.to_labels)
            n = _row_sum(votes)
            post = self.post[a:b]
            np.divide(votes, np.maximum(n, 1)[:, None], out=post)
            post[n == 0] = 1.0 / self.n_k
            self._clamp(post, ix, cls)
            raw += np.asarray(block.T @ post)
            totals += np.einsum("i,ik->k", self.answered_f[a:b], post)
        return _Sweep(raw, totals, -np.inf, 0.0)

    def sweep(self, log_prior: FloatArray, log_conf: FloatArray, *, entropy: bool) -> _Sweep:
        """E-step into ``self.post`` and the next M-step's counts, block by block.

        Rows are shifted by their mean (one BLAS product) rather than their maximum; the
        shifted maximum is then ``>= 0``, so the normaliser is ``>= 1``; a block whose
        spread could overflow ``exp`` is shifted by its row maxima instead. The entropy
        ``-Σ T log T`` (``T`` clipped below at ``CLIP``, answered items) comes from the
        shifted log-posterior, ``log T = s - log Z``, without a logarithm per cell.
        """
        n_k = self.n_k
        raw = np.zeros((self.n_cols, n_k))
        totals = np.zeros(n_k)
        log_lik = 0.0
        t_log_t = 0.0
        clip_term = CLIP * float(np.log(CLIP))
        for a, b, block, ix, cls in self.blocks:
            answered = self.answered_f[a:b]
            shifted: FloatArray = np.asarray(block @ log_conf)
            shifted += log_prior
            shift = _row_sum(shifted)
            shift /= n_k
            shifted -= shift[:, None]
            if float(shifted.max()) > 600.0:
                extra = shifted.max(axis=1)
                shifted -= extra[:, None]
                shift += extra
            post = self.post[a:b]
            np.exp(shifted, out=post)
            norm = _row_sum(post)
            post /= norm[:, None]
            log_norm = np.log(norm)
            if entropy:
                per = np.einsum("ik,ik->i", post, shifted) - log_norm
                tiny = post < CLIP
                if tiny.any():  # clipped cells count CLIP·log CLIP, not T log T
                    rows, cells = np.nonzero(tiny)
                    fix = clip_term - post[rows, cells] * (shifted[rows, cells] - log_norm[rows])
                    per += np.bincount(rows, weights=fix, minlength=b - a)
                if ix.size:  # a clamped row: one cell 1, K - 1 cells at the clip
                    per[ix] = (n_k - 1) * clip_term
                t_log_t += _dot(per, answered)
            if ix.size:  # known items: the likelihood given their truth
                log_norm[ix] = shifted[ix, cls]
                self._clamp(post, ix, cls)
            log_lik += _dot(log_norm, answered) + _dot(shift, answered)
            raw += np.asarray(block.T @ post)
            totals += np.einsum("i,ik->k", answered, post)
        return _Sweep(raw, totals, log_lik, -t_log_t)


class DawidSkene:
    """Dawid–Skene EM estimator of true labels and worker confusion matrices.

    Parameters
    ----------
    n_classes : int, optional
        Number of classes ``K``. Default: ``max(label) + 1`` of the data.
    n_iter : int, default 100
        Maximum number of EM iterations (E-steps).
    tol : float, default 1e-6
        Stop when the stopping criterion improves by less than this.
    smoothing : float, default 0.01
        Additive pseudo-count on each confusion-matrix cell and each class-prior
        entry, ``>= 0``; ``0`` gives the unsmoothed, clipped estimate (module doc).
    stopping : {"log_likelihood", "elbo"}, default "log_likelihood"
        Stopping criterion and step order (module doc).

    Attributes
    ----------
    class_prior_ : ndarray of shape (n_classes,)
        Estimated prior of the true classes.
    confusion_ : ndarray of shape (n_workers, n_classes, n_classes)
        ``confusion_[w, k, l]`` = P(worker ``w`` answers ``l`` | true class ``k``);
        rows sum to 1.
    posterior_ : ndarray of shape (n_items, n_classes)
        P(true class of item ``i`` is ``k`` | all answers); rows sum to 1.
    labels_ : ndarray of shape (n_items,)
        ``argmax`` of ``posterior_`` (ties: lowest class index).
    worker_accuracy_ : ndarray of shape (n_workers,)
        ``Σ_k class_prior_[k] · confusion_[w, k, k]``.
    worker_answers_ : ndarray of shape (n_workers,)
        Number of answers of each worker.
    log_likelihood_ : float
        Marginal log-likelihood of the data under the parameters that produced
        ``posterior_`` (known items: the likelihood given their truth).
    history_ : list of float
        The stopping criterion per iteration (mean log-likelihood or ELBO per answer).
    n_iter_ : int
        EM iterations run.
    converged_ : bool
        Whether ``tol`` was reached before ``n_iter``.
    n_items_, n_workers_, n_classes_ : int
        Sizes inferred from the data (``max index + 1``) or given.

    Examples
    --------
    >>> import numpy as np
    >>> answers = np.array([[0, 0, 1], [0, 1, 1], [0, 2, 0], [1, 0, 0], [1, 1, 0]])
    >>> model = DawidSkene(n_classes=2).fit(answers)
    >>> model.labels_.tolist()
    [1, 0]
    """

    def __init__(
        self,
        n_classes: int | None = None,
        n_iter: int = 100,
        tol: float = 1e-6,
        smoothing: float = 0.01,
        stopping: Stopping = "log_likelihood",
    ) -> None:
        self.n_classes = n_classes
        self.n_iter = n_iter
        self.tol = tol
        self.smoothing = smoothing
        self.stopping = stopping

    def get_params(self) -> dict[str, Any]:
        """Hyper-parameters as a dict (scikit-learn convention)."""
        return {
            "n_classes": self.n_classes,
            "n_iter": self.n_iter,
            "tol": self.tol,
            "smoothing": self.smoothing,
            "stopping": self.stopping,
        }

    def _check(
        self, labels: npt.ArrayLike, n_items: int | None, n_workers: int | None
    ) -> tuple[IntArray, IntArray, IntArray, int, int, int]:
        if self.n_iter < 1:
            raise ValueError(f"n_iter must be >= 1, got {self.n_iter}")
        if not self.smoothing >= 0:
            raise ValueError(f"smoothing must be >= 0, got {self.smoothing}")
        if not self.tol >= 0:
            raise ValueError(f"tol must be >= 0, got {self.tol}")
        if self.stopping not in ("log_likelihood", "elbo"):
            raise ValueError(f"stopping must be 'log_likelihood' or 'elbo', got {self.stopping!r}")
        arr = np.asarray(labels)
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise ValueError(f"labels must have shape (n_answers, 3), got {arr.shape}")
        if arr.shape[0] == 0:
            raise ValueError("labels must hold at least one answer")
        if not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"labels must be integer indices, got dtype {arr.dtype}")
        if (arr < 0).any():
            raise ValueError("indices must be >= 0")
        arr = arr.astype(np.intp, copy=False)
        items, workers, answers = arr[:, 0], arr[:, 1], arr[:, 2]
        n_i = int(items.max()) + 1 if n_items is None else n_items
        n_w = int(workers.max()) + 1 if n_workers is None else n_workers
        n_k = int(answers.max()) + 1 if self.n_classes is None else self.n_classes
        if n_k < 1:
            raise ValueError(f"n_classes must be >= 1, got {n_k}")
        for name, col, bound in (("item", items, n_i), ("worker", workers, n_w)):
            if int(col.max()) >= bound:
                raise ValueError(f"{name} index {int(col.max())} >= n_{name}s ({bound})")
        if int(answers.max()) >= n_k:
            raise ValueError(f"label index {int(answers.max())} >= n_classes ({n_k})")
        return items, workers, answers, n_i, n_w, n_k

    def fit(
        self,
        labels: npt.ArrayLike,
        *,
        n_items: int | None = None,
        n_workers: int | None = None,
        known_labels: npt.ArrayLike | Mapping[int, int] | None = None,
        initial_confusion: npt.ArrayLike | None = None,
        initial_strategy: Literal["addition", "assign"] = "addition",
    ) -> Self:
        """Estimate true labels and worker confusion matrices.

        Parameters
        ----------
        labels : array_like of int, shape (n_answers, 3)
            One row per answer: item index, worker index, label index (see
            :func:`encode_answers`). Repeated rows count as repeated answers.
        n_items, n_workers : int, optional
            Sizes of the item and worker axes; default ``max index + 1``.
        known_labels : array_like of int of shape (n_items,), or mapping, optional
            Known true class per item (gold, honeypots), ``-1`` for unknown; or a
            mapping item index -> class. Clamped in every E-step.
        initial_confusion : array_like of shape (n_workers, n_classes, n_classes), optional
            Prior counts ``[w, k, l]`` (true ``k``, answered ``l``) per worker, e.g. an
            earlier fit's confusion times that worker's answers. A worker whose
            matrix sums to 0 has none. Used in the first M-step only.
        initial_strategy : {"addition", "assign"}, default "addition"
            Add the prior counts to the counts from the initial posterior, or replace
            those counts for the workers that have prior counts.

        Returns
        -------
        self
        """
        items, workers, answers, n_i, n_w, n_k = self._check(labels, n_items, n_workers)
        known = _as_known(known_labels, n_i, n_k)
        if initial_strategy not in ("addition", "assign"):
            raise ValueError(
                f"initial_strategy must be 'addition' or 'assign', got {initial_strategy!r}"
            )
        prior_counts = self._initial_counts(initial_confusion, n_w, n_k)
        n_answers = items.shape[0]
        alpha = float(self.smoothing)
        n_cols = n_w * n_k
        columns = workers * n_k + answers  # (worker, given label) column of C
        data = _Data(items, columns, known, n_i, n_cols, n_k)
        observed: BoolArray = np.bincount(columns, minlength=n_cols) > 0

        def m_step(
            raw: FloatArray, totals: FloatArray, first: bool
        ) -> tuple[FloatArray, FloatArray, FloatArray]:
            """Prior, log prior, log confusion in ``(w·K + l, k)`` layout from the counts."""
            mask = observed
            if first and prior_counts is not None:
                given = prior_counts.transpose(0, 2, 1).reshape(n_cols, n_k)  # [(w, l), k]
                if initial_strategy == "assign":
                    has_prior = prior_counts.reshape(n_w, -1).sum(axis=1) > 0
                    raw = np.where(np.repeat(has_prior, n_k)[:, None], given, raw)
                else:
                    raw = raw + given
                mask = observed | (given.sum(axis=1) > 0)
            if alpha > 0:
                prior = (totals + alpha) / (totals.sum() + n_k * alpha)
                log_prior = np.log(prior)
                cells = raw + alpha
            else:
                prior = totals / max(data.n_answered, 1)
                log_prior = np.log(np.maximum(prior, CLIP))
                cells = np.where(mask[:, None], np.maximum(raw, CLIP), 0.0)
            cube = cells.reshape(n_w, n_k, n_k)  # [w, l, k]
            cube = cube / cube.sum(axis=1, keepdims=True)
            with np.errstate(divide="ignore"):
                log_conf = np.log(cube).reshape(n_cols, n_k)
            return prior, log_prior, log_conf

        def elbo(sweep: _Sweep, log_prior: FloatArray, log_conf: FloatArray) -> float:
            raw = sweep.raw
            joint = float(np.sum(raw[observed] * log_conf[observed]))
            joint += float(raw.sum(axis=0) @ log_prior)
            out: float = (joint + sweep.entropy) / n_answers
            return out

        start = data.initial()
        prior, log_prior, log_conf = m_step(start.raw, start.totals, True)
        history: list[float] = []
        log_lik = -np.inf
        converged = False
        iterations = 0
        old = -np.inf
        while iterations < self.n_iter:
            iterations += 1
            sweep = data.sweep(log_prior, log_conf, entropy=self.stopping == "elbo")
            log_lik = sweep.log_lik
            if self.stopping == "elbo":
                prior, log_prior, log_conf = m_step(sweep.raw, sweep.totals, False)
                new = elbo(sweep, log_prior, log_conf)
            else:  # the parameters stay those that produced the posterior
                new = log_lik / n_answers
            history.append(new)
            if new - old < self.tol:
                converged = True
                break
            old = new
            if self.stopping != "elbo" and iterations < self.n_iter:
                prior, log_prior, log_conf = m_step(sweep.raw, sweep.totals, False)

        post = data.post
        confusion = np.exp(log_conf).reshape(n_w, n_k, n_k).transpose(0, 2, 1)
        self.n_items_ = n_i
        self.n_workers_ = n_w
        self.n_classes_ = n_k
        self.class_prior_: FloatArray = prior
        self.confusion_: FloatArray = np.ascontiguousarray(confusion)
        self.posterior_: FloatArray = post
        self.labels_: IntArray = np.argmax(post, axis=1).astype(np.intp)
        self.worker_accuracy_: FloatArray = np.einsum("k,wkk->w", prior, self.confusion_)
        self.worker_answers_: IntArray = np.bincount(workers, minlength=n_w).astype(np.intp)
        self.log_likelihood_ = log_lik
        self.history_: list[float] = history
        self.n_iter_ = iterations
        self.converged_ = converged
        return self

    @staticmethod
    def _initial_counts(initial: npt.ArrayLike | None, n_w: int, n_k: int) -> FloatArray | None:
        if initial is None:
            return None
        arr = np.asarray(initial, dtype=np.float64)
        if arr.shape != (n_w, n_k, n_k):
            raise ValueError(
                f"initial_confusion must have shape ({n_w}, {n_k}, {n_k}), got {arr.shape}"
            )
        if not np.isfinite(arr).all() or (arr < 0).any():
            raise ValueError("initial_confusion must hold finite counts >= 0")
        return arr
