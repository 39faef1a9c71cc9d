"""The goal model of seed 000 (section IV-B): a class, four part names and their features.

The generative model over a demonstration's class c, its four part names p_1..p_4 (one per
block colour: red, yellow, green, blue) and its four colour feature vectors f_1..f_4 (see
:mod:`robots.imitation.features`) is the tree

    P(c, p_1..4, f_1..4) = P(c) * prod_k P(p_k | c) * P(f_k | p_k)

with P(c) and P(p_k | c) categorical and P(f_k | p_k) multinomial over the colour's kept
feature counts. All tables are maximum-likelihood estimates from fully labelled data with
additive (Laplace/Lidstone) smoothing ``alpha`` added to every count:

* ``P(c) = (N_c + alpha) / (N + alpha * C)``,
* ``P(p | c) = (N_cp + alpha) / (N_c + alpha * P_k)`` for colour k,
* ``theta_pj = (N_pj + alpha) / (N_p + alpha * M_k)``, where N_pj is the total count of
  kept feature j over the training grids whose colour-k part is p, N_p = sum_j N_pj and
  M_k the number of kept features. This is exactly scikit-learn's ``MultinomialNB``
  ``feature_log_prob_`` for the colour-k sub-problem (features of colour k, part labels).

The multinomial likelihood is used as ``log P(f | p) = sum_j f_j log theta_pj``: the
multinomial coefficient ``(sum_j f_j)! / prod_j f_j!`` depends on f only, is the same for
every part name, and cancels in every posterior and every MPE comparison, so it is dropped
(``log_prob`` values below are therefore exact posteriors, not joint likelihoods).

Goal inference is exact sum-product / max-product on the tree, in log space. A colour in
``missing`` has its features unobserved: its factor P(f_k | p_k) sums to one over f_k, so the
class posterior ignores that colour and the colour's part marginal is
``sum_c P(c | observed) P(p_k | c)`` (missing-part prediction, seed 000 section V-C).

Memory and passes
-----------------
All tables come from integer sufficient statistics (``class_count_``, ``part_count_``,
``feature_count_``) gathered in one pass over the grids in small chunks, from the sparse
window form of :func:`robots.imitation.features.feature_indices`; no ``(N, 4, 529)`` array
is built when fitting from grids. The counts are additive, so :meth:`GoalModel.without`
gives the model of a held-out split (all demonstrations minus the test ones) by counting
only the test rows, exactly equal to refitting on the rest. Inference runs in chunks of
:data:`INFER_ROWS` rows.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, Self, TypedDict

import numpy as np
from numpy.typing import NDArray

from robots.imitation._grids import COLOURS, N_COLOURS, FloatArray, IntArray, logsumexp
from robots.imitation.features import N_FEATURES, extract_features, grids_uint8, iter_windows

__all__ = ["FORMAT", "FORMAT_VERSION", "INFER_ROWS", "GoalModel", "NotFittedError", "parse_missing"]

#: ``to_dict()["format"]``: identifies a serialised goal model.
FORMAT = "crowdplatform.imitation.GoalModel"
#: ``to_dict()["format_version"]``: bumped whenever the dictionary layout changes.
FORMAT_VERSION = 1

StrArray = NDArray[np.str_]
Missing = Iterable[int | str] | int | str

#: Rows per chunk at inference time (bounds the (rows, C, P_k) temporaries).
INFER_ROWS = 2048
#: Rows per chunk when counting features from grids.
_FIT_ROWS = 1024

Marginals = TypedDict("Marginals", {"class": FloatArray, "parts": list[FloatArray]})
Marginals.__doc__ = """``predict_proba`` result: ``"class"`` (N, C), ``"parts"`` 4 x (N, P_k)."""

Explanation = TypedDict("Explanation", {"class": str, "parts": list[str], "log_prob": float})
Explanation.__doc__ = """One MPE: class name, four part names and log P(explanation | observed)."""


class NotFittedError(ValueError, AttributeError):
    """Raised when a :class:`GoalModel` is used before ``fit`` / ``from_dict``."""


def parse_missing(missing: Iterable[int | str] | int | str) -> NDArray[np.bool_]:
    """Turn a ``missing`` argument into a boolean mask over the four colours.

    Parameters
    ----------
    missing : iterable of int or str, or a single int or str
        Colour indices 0..3 (0 red, 1 yellow, 2 green, 3 blue) and/or colour names
        ``"red"``, ``"yellow"``, ``"green"``, ``"blue"`` (case-insensitive). Repeats are
        allowed; an empty iterable means every colour is observed.

    Returns
    -------
    mask : ndarray of bool, shape (4,)
        True for the colours whose features are unobserved.

    Raises
    ------
    ValueError
        For anything else (other ints, unknown names, bools, floats).
    """
    items: Iterable[Any] = [missing] if isinstance(missing, int | str) else missing
    mask = np.zeros(N_COLOURS, dtype=bool)
    for item in items:
        if isinstance(item, bool | np.bool_):
            raise ValueError(f"missing colour must be an index 0..3 or a colour name, got {item!r}")
        if isinstance(item, int | np.integer) and 0 <= int(item) < N_COLOURS:
            mask[int(item)] = True
        elif isinstance(item, str) and item.lower() in COLOURS:
            mask[COLOURS.index(item.lower())] = True
        else:
            raise ValueError(
                f"missing colour must be an index 0..3 or one of {COLOURS}, got {item!r}"
            )
    return mask


def _as_labels(values: Any) -> StrArray:
    """Labels as a str array; ``None`` becomes ``""`` (an unused colour)."""
    if isinstance(values, np.ndarray) and values.dtype.kind == "U":
        return values
    arr = np.asarray(values, dtype=object)
    is_none = np.vectorize(lambda v: v is None, otypes=[bool])(arr) if arr.size else arr
    return np.where(is_none, "", arr).astype(str)


def _log_normalise(counts: FloatArray, alpha: float) -> FloatArray:
    """Row-wise ``log((counts + alpha) / (row_sum + alpha * n_columns))``."""
    smoothed = counts + alpha
    out: FloatArray = np.log(smoothed) - np.log(smoothed.sum(axis=-1, keepdims=True))
    return out


def _codes(labels: StrArray, vocab: StrArray, what: str) -> IntArray:
    """Index of every label in the sorted ``vocab``; ValueError for unknown labels."""
    idx = np.searchsorted(vocab, labels).astype(np.int64)
    ok = idx < vocab.shape[0]
    ok[ok] = vocab[idx[ok]] == labels[ok]
    if not ok.all():
        unknown = sorted(set(labels[~ok].tolist()))[:5]
        raise ValueError(f"{what} not seen when fitting: {unknown}")
    return idx


def _chunks(n: int, size: int) -> list[slice]:
    return [slice(s, min(s + size, n)) for s in range(0, n, size)] or [slice(0, 0)]


def _exp(logs: Marginals) -> Marginals:
    return {"class": np.exp(logs["class"]), "parts": [np.exp(p) for p in logs["parts"]]}


def _pair_counts(a: IntArray, b: IntArray, shape: tuple[int, int]) -> IntArray:
    """``out[i, j]`` = number of rows with ``a == i`` and ``b == j``."""
    flat = np.bincount(a * shape[1] + b, minlength=shape[0] * shape[1])
    return flat.astype(np.int64).reshape(shape)


def _count_grids(
    grids: NDArray[np.uint8], n_parts: list[int], p_idx: list[IntArray]
) -> list[IntArray]:
    """Per colour ``(P_k, 529)`` feature totals per part, from grids in one chunked pass.

    Every window of every colour adds one to the flat cell ``(colour, part, feature)`` of a
    single table, so each chunk costs one ``bincount`` over its ``4 x 113`` window indices
    per grid (and one weighted ``bincount`` for the 1 x 1 cell counts).
    """
    sizes = np.asarray(n_parts, dtype=np.int64) * N_FEATURES
    colour_offset = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    base = np.stack(p_idx, axis=1) * N_FEATURES + colour_offset[None, :]  # (N, 4)
    total = np.zeros(int(sizes.sum()), dtype=np.int64)
    cell_total = np.zeros(int(sizes.sum()), dtype=np.float64)
    for start, cells, idx in iter_windows(grids, _FIT_ROWS):
        b = base[start : start + idx.shape[0]]
        total += np.bincount((idx + b[:, :, None]).ravel(), minlength=total.shape[0])
        cell_total += np.bincount(b.ravel(), cells.ravel(), minlength=total.shape[0])
    total += np.rint(cell_total).astype(np.int64)  # feature 0 of each (colour, part)
    return [
        t.reshape(p, N_FEATURES)
        for t, p in zip(np.split(total, np.cumsum(sizes)[:-1]), n_parts, strict=True)
    ]


def _count_features(
    feats: NDArray[Any], n_parts: list[int], p_idx: list[IntArray]
) -> list[IntArray]:
    """Per colour ``(P_k, 529)`` feature totals per part, from dense features, chunked.

    Within a chunk the rows are grouped by part name and each group's rows are summed as
    int64 (``np.add.reduceat``): exact, no float conversion of the features.
    """
    totals = [np.zeros((p, N_FEATURES), dtype=np.int64) for p in n_parts]
    for rows in _chunks(feats.shape[0], 4 * INFER_ROWS):
        block = feats[rows]
        for k in range(N_COLOURS):
            parts = p_idx[k][rows]
            order = np.argsort(parts, kind="stable")
            present, starts = np.unique(parts[order], return_index=True)
            sums = np.add.reduceat(block[order, k, :], starts, axis=0, dtype=np.int64)
            totals[k][present] += sums
    return totals


class GoalModel:
    """Goal model with exact inference over the class and the four part names.

    Parameters
    ----------
    alpha : float, default=1.0
        Additive smoothing (> 0) added to every count of every table: class prior, part
        given class and feature given part (see the module docstring for the formulas).
        Larger values pull each table towards uniform; any ``alpha > 0`` keeps every log
        probability finite, also for part names never seen with a class and features never
        seen with a part.
    prune : bool, default=True
        Keep, per colour, only the features that occurred (non-zero count) in the training
        grids for that colour, as seed 000 does; the others are ignored at prediction time.
        With False all 529 features per colour are kept (unseen ones get mass
        ``alpha / (N_p + alpha * 529)``).

    Attributes
    ----------
    classes_ : ndarray of str, shape (C,)
        Sorted class names.
    part_names_ : list of 4 ndarrays of str, shape (P_k,)
        Sorted part names seen per colour (red, yellow, green, blue); ``""`` marks an
        unused colour and is a part name like any other.
    class_log_prior_ : ndarray of float, shape (C,)
        log P(c), smoothed with ``alpha``.
    part_log_prob_ : list of 4 ndarrays of float, shape (C, P_k)
        log P(p_k | c), each row smoothed with ``alpha``.
    kept_features_ : list of 4 ndarrays of int, shape (M_k,)
        Indices into 0..528 of the features used for colour k.
    feature_log_prob_ : list of 4 ndarrays of float, shape (P_k, M_k)
        log theta_pj of the multinomial P(f_k | p_k) over the kept features, smoothed with
        ``alpha`` (equal to ``MultinomialNB(alpha).feature_log_prob_``).
    class_count_ : ndarray of int64, shape (C,)
        Training demonstrations per class (only after ``fit``, not after ``from_dict``).
    part_count_ : list of 4 ndarrays of int64, shape (C, P_k)
        Demonstrations per class and colour-k part name.
    feature_count_ : list of 4 ndarrays of int64, shape (P_k, 529)
        Total count of every feature of colour k over the demonstrations with part p
        (before pruning).
    n_samples_fit_ : int
        Number of training demonstrations.
    """

    def __init__(self, alpha: float = 1.0, prune: bool = True) -> None:
        self.alpha = alpha
        self.prune = prune

    # ------------------------------------------------------------------ fitting
    def fit(self, grids: Any, classes: Any, parts: Any) -> Self:
        """Maximum-likelihood fit (with smoothing ``alpha``) from labelled demonstrations.

        One pass over the grids in chunks of rows, counting each window's feature index
        straight into the per-part tables: memory on top of the inputs is the tables plus
        one chunk, whatever N is.

        Parameters
        ----------
        grids : array-like of int, shape (N, 81)
            The demonstrations (see :func:`robots.imitation.features.extract_features`).
        classes : array-like of str, shape (N,)
            Class name of each demonstration.
        parts : array-like of str, shape (N, 4)
            Part names per colour (red, yellow, green, blue); ``""`` for an unused colour.

        Returns
        -------
        self : GoalModel
        """
        g = grids_uint8(grids)
        classes_, c_idx, names, p_idx = self._labels(g.shape[0], classes, parts)
        counts = _count_grids(g, [n.shape[0] for n in names], p_idx)
        return self._set_tables(classes_, c_idx, names, p_idx, counts)

    def fit_features(self, features: Any, classes: Any, parts: Any) -> Self:
        """Like :meth:`fit` but from precomputed features of shape (N, 4, 529)."""
        feats = self._check_features(features)
        classes_, c_idx, names, p_idx = self._labels(feats.shape[0], classes, parts)
        counts = _count_features(feats, [n.shape[0] for n in names], p_idx)
        return self._set_tables(classes_, c_idx, names, p_idx, counts)

    def without(self, grids: Any, classes: Any, parts: Any) -> GoalModel:
        """The model fitted on the training demonstrations except these, without a refit.

        The counts are additive, so removing demonstrations means counting only them and
        subtracting: ``GoalModel().fit(all).without(test)`` has the same tables, names and
        kept features as ``GoalModel().fit(all minus test)`` (classes and part names left
        without any demonstration disappear, as in a refit). Use it for a held-out split:
        one pass over all rows plus one over the test rows instead of two fits.

        Parameters
        ----------
        grids, classes, parts
            Demonstrations that were part of the training data, as for :meth:`fit`.

        Returns
        -------
        GoalModel
            A new fitted model; ``self`` is unchanged.

        Raises
        ------
        ValueError
            If a label was never seen, the rows were not all in the training data (a count
            would turn negative), nothing would be left, or the model has no counts (it
            came from :meth:`from_dict`).
        """
        self._check_fitted()
        if not hasattr(self, "feature_count_"):
            raise ValueError("this model has no training counts (from_dict); refit instead")
        g = grids_uint8(grids)
        n = g.shape[0]
        y_c, y_p = self._check_labels(n, classes, parts)
        c_idx = _codes(y_c, self.classes_, "class")
        p_idx = [_codes(y_p[:, k], self.part_names_[k], "part name") for k in range(N_COLOURS)]
        removed = _count_grids(g, [p.shape[0] for p in self.part_names_], p_idx)
        class_count = self.class_count_ - np.bincount(c_idx, minlength=self.classes_.shape[0])
        part_count = [
            self.part_count_[k] - _pair_counts(c_idx, p_idx[k], self.part_count_[k].shape)
            for k in range(N_COLOURS)
        ]
        feature_count = [self.feature_count_[k] - removed[k] for k in range(N_COLOURS)]
        if any(np.any(t < 0) for t in (class_count, *part_count, *feature_count)):
            raise ValueError("these demonstrations were not all part of the training data")
        if int(class_count.sum()) == 0:
            raise ValueError("cannot fit a goal model on zero demonstrations")
        keep_c = class_count > 0
        out = GoalModel(alpha=self.alpha, prune=self.prune)
        keep_p = [part_count[k].sum(axis=0) > 0 for k in range(N_COLOURS)]
        out._set_counts(
            self.classes_[keep_c],
            class_count[keep_c],
            [self.part_names_[k][keep_p[k]] for k in range(N_COLOURS)],
            [part_count[k][keep_c][:, keep_p[k]] for k in range(N_COLOURS)],
            [feature_count[k][keep_p[k]] for k in range(N_COLOURS)],
        )
        return out

    def _check_alpha(self) -> float:
        alpha = float(self.alpha)
        if not np.isfinite(alpha) or alpha <= 0:
            raise ValueError(f"alpha must be a finite number > 0, got {self.alpha!r}")
        return alpha

    def _check_labels(self, n: int, classes: Any, parts: Any) -> tuple[StrArray, StrArray]:
        y_c = _as_labels(classes)
        y_p = _as_labels(parts)
        if y_c.shape != (n,):
            raise ValueError(f"classes must have shape ({n},), got {y_c.shape}")
        if y_p.shape != (n, N_COLOURS):
            raise ValueError(f"parts must have shape ({n}, {N_COLOURS}), got {y_p.shape}")
        return y_c, y_p

    def _labels(
        self, n: int, classes: Any, parts: Any
    ) -> tuple[StrArray, IntArray, list[StrArray], list[IntArray]]:
        """Validate hyper-parameters and labels; sorted vocabularies and label indices."""
        self._check_alpha()
        if n == 0:
            raise ValueError("cannot fit a goal model on zero demonstrations")
        y_c, y_p = self._check_labels(n, classes, parts)
        classes_, c_idx = np.unique(y_c, return_inverse=True)
        names, p_idx = [], []
        for k in range(N_COLOURS):
            vocab, idx = np.unique(y_p[:, k], return_inverse=True)
            names.append(vocab)
            p_idx.append(idx.astype(np.int64).reshape(n))
        return classes_, c_idx.astype(np.int64).reshape(n), names, p_idx

    def _set_tables(
        self,
        classes: StrArray,
        c_idx: IntArray,
        names: list[StrArray],
        p_idx: list[IntArray],
        feature_count: list[IntArray],
    ) -> Self:
        shape = (classes.shape[0],)
        self._set_counts(
            classes,
            np.bincount(c_idx, minlength=shape[0]).astype(np.int64),
            names,
            [
                _pair_counts(c_idx, p_idx[k], (shape[0], names[k].shape[0]))
                for k in range(N_COLOURS)
            ],
            feature_count,
        )
        return self

    def _set_counts(
        self,
        classes: StrArray,
        class_count: IntArray,
        names: list[StrArray],
        part_count: list[IntArray],
        feature_count: list[IntArray],
    ) -> None:
        """Learned attributes from the sufficient statistics (smoothed ML, pruning)."""
        alpha = self._check_alpha()
        self.classes_: StrArray = classes
        self.class_count_: IntArray = class_count
        self.part_count_: list[IntArray] = part_count
        self.feature_count_: list[IntArray] = feature_count
        self.class_log_prior_: FloatArray = _log_normalise(class_count.astype(np.float64), alpha)
        self.part_names_: list[StrArray] = list(names)
        self.part_log_prob_: list[FloatArray] = []
        self.kept_features_: list[IntArray] = []
        self.feature_log_prob_: list[FloatArray] = []
        for k in range(N_COLOURS):
            if self.prune:
                kept = np.flatnonzero(feature_count[k].sum(axis=0) > 0).astype(np.int64)
            else:
                kept = np.arange(N_FEATURES, dtype=np.int64)
            self.part_log_prob_.append(_log_normalise(part_count[k].astype(np.float64), alpha))
            self.kept_features_.append(kept)
            table = feature_count[k][:, kept].astype(np.float64)
            self.feature_log_prob_.append(_log_normalise(table, alpha))
        self.n_samples_fit_ = int(class_count.sum())

    # ---------------------------------------------------------------- inference
    def feature_log_likelihood(self, features: Any) -> list[FloatArray]:
        """log P(f_k | p_k) without the multinomial coefficient, for every colour.

        Parameters
        ----------
        features : array-like of int, shape (N, 4, 529)

        Returns
        -------
        list of 4 ndarrays of float, shape (N, P_k)
            ``sum_j f_kj log theta_pj`` over the kept features of colour k.
        """
        self._check_fitted()
        feats = self._check_features(features)
        parts = [self._likelihood(feats[rows]) for rows in _chunks(feats.shape[0], INFER_ROWS)]
        return [np.concatenate([p[k] for p in parts]) for k in range(N_COLOURS)]

    def _likelihood(self, feats: NDArray[Any]) -> list[FloatArray]:
        """Per colour ``(n, P_k)`` log-likelihoods of one chunk of dense features."""
        return [
            feats[:, k, self.kept_features_[k]].astype(np.float64) @ self.feature_log_prob_[k].T
            for k in range(N_COLOURS)
        ]

    def _likelihood_chunks(self, data: Any, from_grids: bool) -> list[list[FloatArray]]:
        """Likelihoods chunk by chunk, from grids or from dense features."""
        self._check_fitted()
        if from_grids:
            g = grids_uint8(data)
            rows = _chunks(g.shape[0], INFER_ROWS)
            return [self._likelihood(extract_features(g[r])) for r in rows]
        feats = self._check_features(data)
        return [self._likelihood(feats[r]) for r in _chunks(feats.shape[0], INFER_ROWS)]

    def _evidence_terms(self, lik: list[FloatArray], mask: NDArray[np.bool_]) -> list[FloatArray]:
        """Per colour, log P(p_k | c) + log P(f_k | p_k), shape (n, C, P_k)."""
        return [
            self.part_log_prob_[k][None, :, :]
            + (np.zeros_like(lik[k]) if mask[k] else lik[k])[:, None, :]
            for k in range(N_COLOURS)
        ]

    def _log_marginals(self, lik: list[FloatArray], mask: NDArray[np.bool_]) -> Marginals:
        terms = self._evidence_terms(lik, mask)
        messages = [logsumexp(t, axis=2) for t in terms]  # each (n, C): log sum_p ...
        log_joint_c = self.class_log_prior_[None, :] + np.sum(messages, axis=0)
        log_evidence = logsumexp(log_joint_c, axis=1)[:, None]
        parts = []
        for k in range(N_COLOURS):
            others = log_joint_c - messages[k]  # prior and the other colours' messages
            parts.append(logsumexp(others[:, :, None] + terms[k], axis=1) - log_evidence)
        return {"class": log_joint_c - log_evidence, "parts": parts}

    def _marginals_of(self, data: Any, missing: Missing, from_grids: bool) -> Marginals:
        mask = parse_missing(missing)
        chunks = [
            self._log_marginals(lik, mask) for lik in self._likelihood_chunks(data, from_grids)
        ]
        return {
            "class": np.concatenate([c["class"] for c in chunks]),
            "parts": [np.concatenate([c["parts"][k] for c in chunks]) for k in range(N_COLOURS)],
        }

    def predict_log_proba_features(self, features: Any, missing: Missing = ()) -> Marginals:
        """Log marginals from precomputed features; see :meth:`predict_proba`."""
        return self._marginals_of(features, missing, from_grids=False)

    def predict_log_proba(self, grids: Any, missing: Missing = ()) -> Marginals:
        """Like :meth:`predict_proba` but returns natural-log probabilities."""
        return self._marginals_of(grids, missing, from_grids=True)

    def predict_proba(self, grids: Any, missing: Missing = ()) -> Marginals:
        """Exact posterior marginals of the class and of each colour's part name.

        Parameters
        ----------
        grids : array-like of int, shape (N, 81)
            Demonstrations to explain.
        missing : iterable of int or str, default=()
            Colours whose features are unobserved: indices 0..3 (red, yellow, green, blue)
            or colour names; see :func:`parse_missing`. Their blocks in ``grids`` are
            ignored and their part marginal comes from the class posterior only.

        Returns
        -------
        dict
            ``"class"``: ndarray (N, C), P(c | observed features), columns in
            ``classes_`` order; ``"parts"``: list of 4 ndarrays (N, P_k),
            P(p_k | observed features), columns in ``part_names_[k]`` order. Rows sum to 1.
        """
        return _exp(self.predict_log_proba(grids, missing))

    def predict_proba_features(self, features: Any, missing: Missing = ()) -> Marginals:
        """Like :meth:`predict_proba` but from precomputed features (N, 4, 529)."""
        return _exp(self.predict_log_proba_features(features, missing))

    def _mpe(
        self, lik: list[FloatArray], mask: NDArray[np.bool_]
    ) -> tuple[IntArray, IntArray, FloatArray]:
        terms = self._evidence_terms(lik, mask)
        best_p = [np.argmax(t, axis=2) for t in terms]  # (n, C): best part given class
        max_msg = [np.max(t, axis=2) for t in terms]
        sum_msg = [logsumexp(t, axis=2) for t in terms]
        score_c = self.class_log_prior_[None, :] + np.sum(max_msg, axis=0)
        log_evidence = logsumexp(self.class_log_prior_[None, :] + np.sum(sum_msg, axis=0), 1)
        c_star = np.argmax(score_c, axis=1).astype(np.int64)
        rows = np.arange(c_star.shape[0])
        p_star = np.stack([bp[rows, c_star] for bp in best_p], axis=1).astype(np.int64)
        p_star = p_star.reshape(c_star.shape[0], N_COLOURS)
        return c_star, p_star, score_c[rows, c_star] - log_evidence

    def _mpe_of(
        self, data: Any, missing: Missing, from_grids: bool
    ) -> tuple[IntArray, IntArray, FloatArray]:
        mask = parse_missing(missing)
        chunks = [self._mpe(lik, mask) for lik in self._likelihood_chunks(data, from_grids)]
        c, p, lp = (np.concatenate([ch[i] for ch in chunks]) for i in range(3))
        return c, p, lp

    def mpe_indices_features(
        self, features: Any, missing: Missing = ()
    ) -> tuple[IntArray, IntArray, FloatArray]:
        """Max-product MPE as indices; see :meth:`mpe`.

        Returns
        -------
        class_index : ndarray of int, shape (N,)
            Index into ``classes_``.
        part_index : ndarray of int, shape (N, 4)
            Column k indexes ``part_names_[k]``.
        log_prob : ndarray of float, shape (N,)
            log P(c*, p*_1..4 | observed features).
        """
        return self._mpe_of(features, missing, from_grids=False)

    def _explanations(
        self, c_star: IntArray, p_star: IntArray, log_prob: FloatArray
    ) -> list[Explanation]:
        classes = self.classes_[c_star].tolist()
        parts = [self.part_names_[k][p_star[:, k]].tolist() for k in range(N_COLOURS)]
        return [
            {
                "class": classes[i],
                "parts": [parts[k][i] for k in range(N_COLOURS)],
                "log_prob": float(log_prob[i]),
            }
            for i in range(len(classes))
        ]

    def mpe_features(self, features: Any, missing: Missing = ()) -> list[Explanation]:
        """Like :meth:`mpe` but from precomputed features (N, 4, 529)."""
        return self._explanations(*self._mpe_of(features, missing, from_grids=False))

    def mpe(self, grids: Any, missing: Missing = ()) -> list[Explanation]:
        """Most probable joint explanation (class and four part names) per grid.

        Computed by max-product on the tree: for each class the best part of every colour,
        then the best class. Ties go to the first name in sorted order. A ``missing``
        colour (see :meth:`predict_proba`) still gets a part name: the most probable one
        jointly with the rest, given the observed colours only.

        Parameters
        ----------
        grids : array-like of int, shape (N, 81)
        missing : iterable of int or str, default=()

        Returns
        -------
        list of N dicts
            ``{"class": str, "parts": [red, yellow, green, blue] (4 str),
            "log_prob": float}`` where ``log_prob`` is the natural log of the posterior
            probability P(c*, p*_1..4 | observed features) of that explanation.
        """
        return self._explanations(*self._mpe_of(grids, missing, from_grids=True))

    # ------------------------------------------------------------------ scoring
    def accuracy(self, grids: Any, classes: Any, parts: Any) -> dict[str, Any]:
        """Accuracies of the marginal argmax predictions against labels.

        Returns
        -------
        dict
            ``"class"`` (float), ``"parts"`` (4 floats, ``""`` labels included),
            ``"all_four"`` (float, all four part names right at once) and ``"missing"``
            (4 floats: colour k's part predicted with colour k missing, over the
            demonstrations where colour k is used, i.e. its label is not ``""``; NaN if
            none is).
        """
        return self._accuracy(grids, classes, parts, from_grids=True)

    def accuracy_features(self, features: Any, classes: Any, parts: Any) -> dict[str, Any]:
        """Like :meth:`accuracy` but from precomputed features (N, 4, 529)."""
        return self._accuracy(features, classes, parts, from_grids=False)

    def _accuracy(self, data: Any, classes: Any, parts: Any, from_grids: bool) -> dict[str, Any]:
        y_c = _as_labels(classes)
        y_p = _as_labels(parts)
        no_mask = np.zeros(N_COLOURS, dtype=bool)
        right_c = 0
        right_p = np.zeros(N_COLOURS, dtype=np.int64)
        right_all = 0
        right_missing = np.zeros(N_COLOURS, dtype=np.int64)
        start = 0
        for lik in self._likelihood_chunks(data, from_grids):  # likelihoods computed once
            rows = slice(start, start + lik[0].shape[0])
            start = rows.stop
            proba = self._log_marginals(lik, no_mask)
            right_c += int(np.sum(self.classes_[np.argmax(proba["class"], axis=1)] == y_c[rows]))
            hits = np.stack(
                [
                    self.part_names_[k][np.argmax(proba["parts"][k], axis=1)] == y_p[rows, k]
                    for k in range(N_COLOURS)
                ],
                axis=1,
            )
            right_p += hits.sum(axis=0)
            right_all += int(hits.all(axis=1).sum())
            for k in range(N_COLOURS):
                used = y_p[rows, k] != ""
                if used.any():
                    mask = no_mask.copy()
                    mask[k] = True
                    pk = self._log_marginals(lik, mask)["parts"][k]
                    pred = self.part_names_[k][np.argmax(pk, axis=1)]
                    right_missing[k] += int(np.sum(pred[used] == y_p[rows, k][used]))
        n = max(start, 1)
        n_used = (y_p != "").sum(axis=0)
        return {
            "class": right_c / n if start else float("nan"),
            "parts": [float(v) / n for v in right_p],
            "all_four": right_all / n,
            "missing": [
                float(right_missing[k]) / int(n_used[k]) if n_used[k] else float("nan")
                for k in range(N_COLOURS)
            ],
        }

    def score(self, grids: Any, classes: Any) -> float:
        """Mean accuracy of the most probable class (scikit-learn's ``score``)."""
        log_c = self.predict_log_proba(grids)["class"]
        return float(np.mean(self.classes_[np.argmax(log_c, axis=1)] == _as_labels(classes)))

    # ------------------------------------------------------------ serialisation
    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable copy of the hyper-parameters and fitted tables.

        Returns
        -------
        dict
            ``{"format": FORMAT, "format_version": 1, "params": {"alpha", "prune"},
            "n_features": 529, "n_samples_fit": int, "colours": [4 names],
            "classes": [C str], "class_log_prior": [C float],
            "part_names": 4 x [P_k str], "part_log_prob": 4 x C x P_k floats,
            "kept_features": 4 x [M_k int], "feature_log_prob": 4 x P_k x M_k floats}``;
            only lists, str, int, float and bool, all finite. ``json.dumps`` /
            ``json.loads`` then :meth:`from_dict` restores a model that predicts exactly
            the same.
        """
        self._check_fitted()
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "params": {"alpha": float(self.alpha), "prune": bool(self.prune)},
            "n_features": N_FEATURES,
            "n_samples_fit": self.n_samples_fit_,
            "colours": list(COLOURS),
            "classes": self.classes_.tolist(),
            "class_log_prior": self.class_log_prior_.tolist(),
            "part_names": [names.tolist() for names in self.part_names_],
            "part_log_prob": [t.tolist() for t in self.part_log_prob_],
            "kept_features": [t.tolist() for t in self.kept_features_],
            "feature_log_prob": [t.tolist() for t in self.feature_log_prob_],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> GoalModel:
        """Rebuild a fitted model from :meth:`to_dict` output.

        Raises
        ------
        ValueError
            If the format, version or any table shape does not match.
        """
        if data.get("format") != FORMAT or data.get("format_version") != FORMAT_VERSION:
            raise ValueError(f"not a {FORMAT} version {FORMAT_VERSION} dictionary")
        try:
            params = data["params"]
            model = cls(alpha=float(params["alpha"]), prune=bool(params["prune"]))
            model.classes_ = np.asarray(data["classes"], dtype=str)
            model.class_log_prior_ = np.asarray(data["class_log_prior"], dtype=np.float64)
            model.part_names_ = [np.asarray(v, dtype=str) for v in data["part_names"]]
            model.part_log_prob_ = [np.asarray(v, np.float64) for v in data["part_log_prob"]]
            model.kept_features_ = [np.asarray(v, np.int64) for v in data["kept_features"]]
            model.feature_log_prob_ = [np.asarray(v, np.float64) for v in data["feature_log_prob"]]
            model.n_samples_fit_ = int(data["n_samples_fit"])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"malformed goal model dictionary: {exc}") from exc
        model._check_tables()
        return model

    # ----------------------------------------------------------------- checking
    def _check_fitted(self) -> None:
        if not hasattr(self, "feature_log_prob_"):
            raise NotFittedError("this GoalModel is not fitted yet; call fit() first")

    def _check_tables(self) -> None:
        n_c = self.classes_.shape[0]
        ok = self.classes_.ndim == 1 and self.class_log_prior_.shape == (n_c,)
        ok = ok and all(
            len(t) == N_COLOURS
            for t in (
                self.part_names_,
                self.part_log_prob_,
                self.kept_features_,
                self.feature_log_prob_,
            )
        )
        for k in range(N_COLOURS if ok else 0):
            n_p = self.part_names_[k].shape[0]
            kept = self.kept_features_[k]
            ok = ok and self.part_log_prob_[k].shape == (n_c, n_p)
            ok = ok and kept.ndim == 1 and bool(np.all((kept >= 0) & (kept < N_FEATURES)))
            ok = ok and self.feature_log_prob_[k].shape == (n_p, kept.shape[0])
        if not ok:
            raise ValueError("goal model tables have inconsistent shapes")
        tables = [self.class_log_prior_, *self.part_log_prob_, *self.feature_log_prob_]
        if not all(np.all(np.isfinite(t)) for t in tables):
            raise ValueError("goal model log probabilities must all be finite")

    def _check_features(self, features: Any) -> NDArray[Any]:
        feats = np.asarray(features)
        if feats.ndim == 2:
            feats = feats[None]
        if feats.ndim != 3 or feats.shape[1:] != (N_COLOURS, N_FEATURES):
            raise ValueError(f"features must have shape (N, 4, {N_FEATURES}), got {feats.shape}")
        if not (np.issubdtype(feats.dtype, np.integer) or feats.dtype == np.bool_):
            feats = feats.astype(np.int64)  # truncates like before; integers pass uncopied
        return feats

    def __repr__(self) -> str:
        return f"GoalModel(alpha={self.alpha!r}, prune={self.prune!r})"
