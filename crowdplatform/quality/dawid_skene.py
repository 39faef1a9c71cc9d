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
* ``smoothing`` is an additive (Dirichlet) pseudo-count on every confusion-matrix
  cell and on the prior, so a worker who never saw class ``k`` gets a uniform row and
  no probability is ever exactly 0.
* Convergence: stop when the mean log-likelihood per answer improves by less than
  ``tol``, or after ``n_iter`` iterations.
* ``worker_accuracy_[w] = Σ_k class_prior_[k] · confusion_[w, k, k]``: the
  probability that the worker answers a random item correctly.
* Items with no answers get the class prior as their posterior.

The hot path is vectorised: per iteration a constant number of numpy operations over
all answers (``np.bincount``), no Python loop over answers, items or workers.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable
from typing import Any, Self

import numpy as np
import numpy.typing as npt

__all__ = ["DawidSkene", "encode_answers"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]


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
    item_ix: dict[Hashable, int] = {}
    worker_ix: dict[Hashable, int] = {}
    label_ix: dict[Hashable, int] = {}
    fixed = classes is not None
    if classes is not None:
        for c in classes:
            label_ix.setdefault(c, len(label_ix))
    rows: list[tuple[int, int, int]] = []
    for item, worker, label in answers:
        if label not in label_ix:
            if fixed:
                raise ValueError(f"label {label!r} is not one of the classes")
            label_ix[label] = len(label_ix)
        rows.append(
            (
                item_ix.setdefault(item, len(item_ix)),
                worker_ix.setdefault(worker, len(worker_ix)),
                label_ix[label],
            )
        )
    triples = np.asarray(rows, dtype=np.intp).reshape(-1, 3)
    return triples, list(item_ix), list(worker_ix), list(label_ix)


def _weighted_bincount(index: IntArray, weights: FloatArray, size: int) -> FloatArray:
    """``np.bincount`` with weights (typed: numpy's stubs say intp, it is float64)."""
    out: FloatArray = np.asarray(
        np.bincount(index, weights=weights, minlength=size), dtype=np.float64
    )
    return out


def _logsumexp_rows(a: FloatArray) -> FloatArray:
    top = a.max(axis=1, keepdims=True)
    out: FloatArray = np.log(np.exp(a - top).sum(axis=1)) + top[:, 0]
    return out


class DawidSkene:
    """Dawid–Skene EM estimator of true labels and worker confusion matrices.

    Parameters
    ----------
    n_classes : int, optional
        Number of classes ``K``. Default: ``max(label) + 1`` of the data.
    n_iter : int, default 100
        Maximum number of EM iterations.
    tol : float, default 1e-6
        Stop when the mean log-likelihood per answer improves by less than this.
    smoothing : float, default 0.01
        Additive pseudo-count on each confusion-matrix cell and each class-prior
        entry; must be ``> 0`` (keeps every probability positive).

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
        Marginal log-likelihood of the data at the final parameters.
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
    ) -> None:
        self.n_classes = n_classes
        self.n_iter = n_iter
        self.tol = tol
        self.smoothing = smoothing

    def get_params(self) -> dict[str, Any]:
        """Hyper-parameters as a dict (scikit-learn convention)."""
        return {
            "n_classes": self.n_classes,
            "n_iter": self.n_iter,
            "tol": self.tol,
            "smoothing": self.smoothing,
        }

    def _check(
        self, labels: npt.ArrayLike, n_items: int | None, n_workers: int | None
    ) -> tuple[IntArray, IntArray, IntArray, int, int, int]:
        if self.n_iter < 1:
            raise ValueError(f"n_iter must be >= 1, got {self.n_iter}")
        if not self.smoothing > 0:
            raise ValueError(f"smoothing must be > 0, got {self.smoothing}")
        if not self.tol >= 0:
            raise ValueError(f"tol must be >= 0, got {self.tol}")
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
    ) -> Self:
        """Estimate true labels and worker confusion matrices.

        Parameters
        ----------
        labels : array_like of int, shape (n_answers, 3)
            One row per answer: item index, worker index, label index (see
            :func:`encode_answers`). Repeated rows count as repeated answers.
        n_items, n_workers : int, optional
            Sizes of the item and worker axes; default ``max index + 1``.

        Returns
        -------
        self
        """
        items, workers, answers, n_i, n_w, n_k = self._check(labels, n_items, n_workers)
        n_answers = items.shape[0]
        alpha = float(self.smoothing)
        classes = np.arange(n_k, dtype=np.intp)

        # flat indices, computed once: (item, k) and (worker, k, label) cells
        item_k = (items[:, None] * n_k + classes[None, :]).ravel()
        worker_k_l = ((workers[:, None] * n_k + classes[None, :]) * n_k + answers[:, None]).ravel()
        answered = np.bincount(items, minlength=n_i) > 0

        # initial posterior: soft majority vote
        votes = np.bincount(items * n_k + answers, minlength=n_i * n_k).reshape(n_i, n_k)
        totals = votes.sum(axis=1, keepdims=True)
        posterior: FloatArray = np.where(
            totals > 0, votes / np.maximum(totals, 1), 1.0 / n_k
        ).astype(np.float64)

        prior: FloatArray = np.full(n_k, 1.0 / n_k)
        confusion: FloatArray = np.full((n_w, n_k, n_k), 1.0 / n_k)
        log_lik = -np.inf
        converged = False
        iterations = 0
        while iterations < self.n_iter:
            iterations += 1
            # M-step
            prior_counts = posterior[answered].sum(axis=0) + alpha
            prior = prior_counts / prior_counts.sum()
            cells = _weighted_bincount(worker_k_l, posterior[items].ravel(), n_w * n_k * n_k)
            cells = cells.reshape(n_w, n_k, n_k) + alpha
            confusion = cells / cells.sum(axis=2, keepdims=True)

            # E-step
            log_conf = np.log(confusion)
            per_answer = log_conf[workers, :, answers]  # (n_answers, n_k)
            log_post = _weighted_bincount(item_k, per_answer.ravel(), n_i * n_k)
            log_post = log_post.reshape(n_i, n_k) + np.log(prior)[None, :]
            norm = _logsumexp_rows(log_post)
            posterior = np.exp(log_post - norm[:, None])

            new_log_lik = float(norm[answered].sum())
            improvement = (new_log_lik - log_lik) / n_answers
            log_lik = new_log_lik
            if improvement < self.tol:
                converged = True
                break

        self.n_items_ = n_i
        self.n_workers_ = n_w
        self.n_classes_ = n_k
        self.class_prior_: FloatArray = prior
        self.confusion_: FloatArray = confusion
        self.posterior_: FloatArray = posterior
        self.labels_: IntArray = np.argmax(posterior, axis=1).astype(np.intp)
        self.worker_accuracy_: FloatArray = np.einsum("k,wkk->w", prior, confusion)
        self.worker_answers_: IntArray = np.bincount(workers, minlength=n_w).astype(np.intp)
        self.log_likelihood_ = log_lik
        self.n_iter_ = iterations
        self.converged_ = converged
        return self
