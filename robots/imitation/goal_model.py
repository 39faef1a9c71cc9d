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
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, Self, TypedDict

import numpy as np
from numpy.typing import NDArray

from robots.imitation._grids import COLOURS, N_COLOURS, FloatArray, IntArray, logsumexp
from robots.imitation.features import N_FEATURES, extract_features

__all__ = ["FORMAT", "FORMAT_VERSION", "GoalModel", "NotFittedError", "parse_missing"]

#: ``to_dict()["format"]``: identifies a serialised goal model.
FORMAT = "crowdplatform.imitation.GoalModel"
#: ``to_dict()["format_version"]``: bumped whenever the dictionary layout changes.
FORMAT_VERSION = 1

StrArray = NDArray[np.str_]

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
    arr = np.asarray(values, dtype=object)
    is_none = np.vectorize(lambda v: v is None, otypes=[bool])(arr) if arr.size else arr
    return np.where(is_none, "", arr).astype(str)


def _log_normalise(counts: FloatArray, alpha: float) -> FloatArray:
    """Row-wise ``log((counts + alpha) / (row_sum + alpha * n_columns))``."""
    smoothed = counts + alpha
    out: FloatArray = np.log(smoothed) - np.log(smoothed.sum(axis=-1, keepdims=True))
    return out


def _onehot(labels: StrArray, vocab: StrArray) -> FloatArray:
    idx = np.searchsorted(vocab, labels)
    out = np.zeros((labels.shape[0], vocab.shape[0]))
    out[np.arange(labels.shape[0]), idx] = 1.0
    return out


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
    n_samples_fit_ : int
        Number of training demonstrations.
    """

    def __init__(self, alpha: float = 1.0, prune: bool = True) -> None:
        self.alpha = alpha
        self.prune = prune

    # ------------------------------------------------------------------ fitting
    def fit(self, grids: Any, classes: Any, parts: Any) -> Self:
        """Maximum-likelihood fit (with smoothing ``alpha``) from labelled demonstrations.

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
        return self.fit_features(extract_features(grids), classes, parts)

    def fit_features(self, features: Any, classes: Any, parts: Any) -> Self:
        """Like :meth:`fit` but from precomputed features of shape (N, 4, 529)."""
        alpha = float(self.alpha)
        if not np.isfinite(alpha) or alpha <= 0:
            raise ValueError(f"alpha must be a finite number > 0, got {self.alpha!r}")
        feats = self._check_features(features)
        y_c = _as_labels(classes)
        y_p = _as_labels(parts)
        n = feats.shape[0]
        if n == 0:
            raise ValueError("cannot fit a goal model on zero demonstrations")
        if y_c.shape != (n,):
            raise ValueError(f"classes must have shape ({n},), got {y_c.shape}")
        if y_p.shape != (n, N_COLOURS):
            raise ValueError(f"parts must have shape ({n}, {N_COLOURS}), got {y_p.shape}")

        self.classes_: StrArray = np.unique(y_c)
        onehot_c = _onehot(y_c, self.classes_)
        self.class_log_prior_: FloatArray = _log_normalise(onehot_c.sum(axis=0), alpha)
        self.part_names_: list[StrArray] = []
        self.part_log_prob_: list[FloatArray] = []
        self.kept_features_: list[IntArray] = []
        self.feature_log_prob_: list[FloatArray] = []
        for k in range(N_COLOURS):  # four colours, each a vectorised sub-problem
            names = np.unique(y_p[:, k])
            onehot_p = _onehot(y_p[:, k], names)
            f_k = feats[:, k, :].astype(np.float64)
            if self.prune:
                kept = np.flatnonzero(f_k.sum(axis=0) > 0).astype(np.int64)
            else:
                kept = np.arange(N_FEATURES, dtype=np.int64)
            self.part_names_.append(names)
            self.part_log_prob_.append(_log_normalise(onehot_c.T @ onehot_p, alpha))
            self.kept_features_.append(kept)
            self.feature_log_prob_.append(_log_normalise(onehot_p.T @ f_k[:, kept], alpha))
        self.n_samples_fit_ = int(n)
        return self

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
        feats = self._check_features(features).astype(np.float64)
        return [
            feats[:, k, self.kept_features_[k]] @ self.feature_log_prob_[k].T
            for k in range(N_COLOURS)
        ]

    def _evidence_terms(
        self, features: Any, missing: Iterable[int | str] | int | str
    ) -> list[FloatArray]:
        """Per colour, log P(p_k | c) + log P(f_k | p_k), shape (N, C, P_k)."""
        mask = parse_missing(missing)
        lik = self.feature_log_likelihood(features)
        return [
            self.part_log_prob_[k][None, :, :]
            + (np.zeros_like(lik[k]) if mask[k] else lik[k])[:, None, :]
            for k in range(N_COLOURS)
        ]

    def predict_log_proba_features(
        self, features: Any, missing: Iterable[int | str] | int | str = ()
    ) -> Marginals:
        """Log marginals from precomputed features; see :meth:`predict_proba`."""
        terms = self._evidence_terms(features, missing)
        messages = [logsumexp(t, axis=2) for t in terms]  # each (N, C): log sum_p ...
        log_joint_c = self.class_log_prior_[None, :] + np.sum(messages, axis=0)
        log_evidence = logsumexp(log_joint_c, axis=1)[:, None]
        parts = []
        for k in range(N_COLOURS):
            others = log_joint_c - messages[k]  # prior and the other colours' messages
            parts.append(logsumexp(others[:, :, None] + terms[k], axis=1) - log_evidence)
        return {"class": log_joint_c - log_evidence, "parts": parts}

    def predict_log_proba(
        self, grids: Any, missing: Iterable[int | str] | int | str = ()
    ) -> Marginals:
        """Like :meth:`predict_proba` but returns natural-log probabilities."""
        return self.predict_log_proba_features(extract_features(grids), missing)

    def predict_proba(self, grids: Any, missing: Iterable[int | str] | int | str = ()) -> Marginals:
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
        return self.predict_proba_features(extract_features(grids), missing)

    def predict_proba_features(
        self, features: Any, missing: Iterable[int | str] | int | str = ()
    ) -> Marginals:
        """Like :meth:`predict_proba` but from precomputed features (N, 4, 529)."""
        logs = self.predict_log_proba_features(features, missing)
        return {"class": np.exp(logs["class"]), "parts": [np.exp(p) for p in logs["parts"]]}

    def mpe_indices_features(
        self, features: Any, missing: Iterable[int | str] | int | str = ()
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
        terms = self._evidence_terms(features, missing)
        best_p = [np.argmax(t, axis=2) for t in terms]  # (N, C): best part given class
        max_msg = [np.max(t, axis=2) for t in terms]
        sum_msg = [logsumexp(t, axis=2) for t in terms]
        score_c = self.class_log_prior_[None, :] + np.sum(max_msg, axis=0)
        log_evidence = logsumexp(self.class_log_prior_[None, :] + np.sum(sum_msg, axis=0), 1)
        c_star = np.argmax(score_c, axis=1).astype(np.int64)
        rows = np.arange(c_star.shape[0])
        p_star = np.stack([bp[rows, c_star] for bp in best_p], axis=1).astype(np.int64)
        return c_star, p_star, score_c[rows, c_star] - log_evidence

    def mpe_features(
        self, features: Any, missing: Iterable[int | str] | int | str = ()
    ) -> list[Explanation]:
        """Like :meth:`mpe` but from precomputed features (N, 4, 529)."""
        c_star, p_star, log_prob = self.mpe_indices_features(features, missing)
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

    def mpe(self, grids: Any, missing: Iterable[int | str] | int | str = ()) -> list[Explanation]:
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
        return self.mpe_features(extract_features(grids), missing)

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
        return self.accuracy_features(extract_features(grids), classes, parts)

    def accuracy_features(self, features: Any, classes: Any, parts: Any) -> dict[str, Any]:
        """Like :meth:`accuracy` but from precomputed features (N, 4, 529)."""
        y_c = _as_labels(classes)
        y_p = _as_labels(parts)
        proba = self.predict_log_proba_features(features)
        pred_c = self.classes_[np.argmax(proba["class"], axis=1)]
        hits = np.stack(
            [
                self.part_names_[k][np.argmax(proba["parts"][k], axis=1)] == y_p[:, k]
                for k in range(N_COLOURS)
            ],
            axis=1,
        )
        missing = []
        for k in range(N_COLOURS):
            used = y_p[:, k] != ""
            if not used.any():
                missing.append(float("nan"))
                continue
            pk = self.predict_log_proba_features(features, missing=(k,))["parts"][k]
            pred = self.part_names_[k][np.argmax(pk, axis=1)]
            missing.append(float(np.mean(pred[used] == y_p[used, k])))
        return {
            "class": float(np.mean(pred_c == y_c)),
            "parts": [float(v) for v in hits.mean(axis=0)],
            "all_four": float(np.mean(hits.all(axis=1))),
            "missing": missing,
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

    def _check_features(self, features: Any) -> IntArray:
        feats = np.asarray(features)
        if feats.ndim == 2:
            feats = feats[None]
        if feats.ndim != 3 or feats.shape[1:] != (N_COLOURS, N_FEATURES):
            raise ValueError(f"features must have shape (N, 4, {N_FEATURES}), got {feats.shape}")
        return feats.astype(np.int64, copy=False)

    def __repr__(self) -> str:
        return f"GoalModel(alpha={self.alpha!r}, prune={self.prune!r})"
