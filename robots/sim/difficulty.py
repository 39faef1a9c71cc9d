"""PURE (numpy only): task difficulty of block models, hand-set and learned from builds.

Seed 000 scores how hard a model is to build with a hand-set heuristic,
``d = w_n d_n + w_b d_b`` (eq. 2; block count and closeness to the workspace boundary,
computed by :func:`robots.imitation.search.difficulty`), and names "self-learning of
heuristic measures of task-difficulty" as future work. This module does that:

* :func:`grid_features` -- interpretable features of a grid (block count, abutting pairs,
  boundary closeness, shape descriptors), vectorised over grids;
* :class:`L2LogisticRegression` -- logistic regression with an L2 penalty, fitted by
  Newton's method (scikit-learn conventions);
* :class:`LearnedDifficulty` -- features -> standardisation -> logistic model of
  P(build fails), learned from the arm's build outcomes;
* :func:`compare_difficulty` / :func:`evaluate_outcomes` -- learned model against the
  hand-set d (and a constant predictor) on held-out builds: log-loss and ROC AUC.

Everything here takes grids as ``(N, 81)`` cell codes (0 empty, 1..4 colours).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.imitation.search import boundary_closeness
from robots.imitation.search import difficulty as hand_set_difficulty

__all__ = [
    "FEATURES",
    "L2LogisticRegression",
    "LearnedDifficulty",
    "compare_difficulty",
    "evaluate_outcomes",
    "grid_features",
    "hand_set_difficulty",
    "log_loss",
    "roc_auc",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_SIDE = 9
_N_CELLS = _SIDE * _SIDE

#: Names of the columns of :func:`grid_features`, in order.
FEATURES = (
    "n_blocks",
    "abutting_pairs",
    "diagonal_pairs",
    "mean_boundary",
    "max_boundary",
    "outer_ring_blocks",
    "abutting_boundary",
    "sandwiched_blocks",
    "crowded_blocks",
    "components",
    "bbox_fill",
    "longest_run",
)


def _as_filled(grids: Any) -> NDArray[np.bool_]:
    """(N, 81) or (81,) cell codes -> (N, 9, 9) occupancy."""
    arr = np.asarray(grids)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != _N_CELLS:
        raise ValueError(f"grids must have shape (N, {_N_CELLS}), got {arr.shape}")
    if arr.size and (arr.min() < 0 or arr.max() > 4):
        raise ValueError("cell codes must lie in 0..4")
    out: NDArray[np.bool_] = (arr > 0).reshape(-1, _SIDE, _SIDE)
    return out


def _components(filled: NDArray[np.bool_]) -> IntArray:
    """Number of 4-connected groups of blocks in each grid, shape (N,).

    Labels start as the cell index and repeatedly take the smallest label among filled
    4-neighbours until nothing changes; a group's label is then its smallest cell index.
    """
    n = filled.shape[0]
    big = _N_CELLS
    labels = np.where(filled, np.arange(_N_CELLS).reshape(1, _SIDE, _SIDE), big)
    for _ in range(_N_CELLS):
        padded = np.pad(labels, ((0, 0), (1, 1), (1, 1)), constant_values=big)
        neighbours = np.minimum.reduce(
            [
                padded[:, :-2, 1:-1],
                padded[:, 2:, 1:-1],
                padded[:, 1:-1, :-2],
                padded[:, 1:-1, 2:],
                labels,
            ]
        )
        new = np.where(filled, neighbours, big)
        if np.array_equal(new, labels):
            break
        labels = new
    roots = labels == np.arange(_N_CELLS).reshape(1, _SIDE, _SIDE)
    out: IntArray = (roots & filled).reshape(n, -1).sum(axis=1).astype(np.int64)
    return out


def _longest_run(filled: NDArray[np.bool_]) -> IntArray:
    """Longest straight line of adjacent blocks (a row or a column), shape (N,)."""
    best = np.zeros(filled.shape[0], dtype=np.int64)
    for a in (filled, np.swapaxes(filled, 1, 2)):
        run = np.zeros(a.shape[:2], dtype=np.int64)
        for c in range(_SIDE):
            run = np.where(a[:, :, c], run + 1, 0)
            best = np.maximum(best, run.max(axis=1))
    return best


def grid_features(grids: Any) -> FloatArray:
    """Difficulty features of each grid, shape (N, len(FEATURES)); names in :data:`FEATURES`.

    Parameters
    ----------
    grids : array-like of int, shape (N, 81) or (81,)
        Row-major 9 x 9 models, 0 empty, 1..4 colours.

    Returns
    -------
    X : ndarray of float, shape (N, 12)
        ``n_blocks``; ``abutting_pairs`` (edge-sharing pairs of blocks) and
        ``diagonal_pairs`` (corner-sharing); ``mean_boundary`` (the paper's d_b: mean
        Chebyshev closeness to the boundary, 0 centre .. 1 outer ring), ``max_boundary``
        and ``outer_ring_blocks``; ``abutting_boundary`` (sum over abutting pairs of their
        mean closeness: noisy placements next to a neighbour); ``sandwiched_blocks``
        (blocks between two opposite neighbours), ``crowded_blocks`` (three or four
        neighbours); the shape: ``components`` (4-connected groups), ``bbox_fill``
        (blocks / area of their bounding box, 0 when empty) and ``longest_run``.
    """
    f = _as_filled(grids)
    n = f.shape[0]
    fi = f.astype(np.int64)
    closeness = boundary_closeness().reshape(_SIDE, _SIDE)

    horiz = f[:, :, :-1] & f[:, :, 1:]
    vert = f[:, :-1, :] & f[:, 1:, :]
    diag = f[:, :-1, :-1] & f[:, 1:, 1:]
    anti = f[:, :-1, 1:] & f[:, 1:, :-1]
    n_blocks = fi.reshape(n, -1).sum(axis=1)
    abutting = horiz.reshape(n, -1).sum(axis=1) + vert.reshape(n, -1).sum(axis=1)
    diagonal = diag.reshape(n, -1).sum(axis=1) + anti.reshape(n, -1).sum(axis=1)

    cl = np.where(f, closeness, 0.0)
    mean_b = cl.reshape(n, -1).sum(axis=1) / np.maximum(n_blocks, 1)
    max_b = cl.reshape(n, -1).max(axis=1)
    outer = (f & (closeness == 1.0)).reshape(n, -1).sum(axis=1)
    pair_h = (closeness[:, :-1] + closeness[:, 1:]) / 2
    pair_v = (closeness[:-1, :] + closeness[1:, :]) / 2
    ab_boundary = (horiz * pair_h).reshape(n, -1).sum(axis=1) + (vert * pair_v).reshape(n, -1).sum(
        axis=1
    )

    p = np.pad(fi, ((0, 0), (1, 1), (1, 1)))
    left, right = p[:, 1:-1, :-2], p[:, 1:-1, 2:]
    up, down = p[:, :-2, 1:-1], p[:, 2:, 1:-1]
    sandwiched = (f & (((left & right) | (up & down)) > 0)).reshape(n, -1).sum(axis=1)
    crowded = (f & ((left + right + up + down) >= 3)).reshape(n, -1).sum(axis=1)

    rows = f.any(axis=2)
    cols = f.any(axis=1)
    idx = np.arange(_SIDE)
    height = np.where(rows, idx, -1).max(axis=1) - np.where(rows, idx, _SIDE).min(axis=1) + 1
    width = np.where(cols, idx, -1).max(axis=1) - np.where(cols, idx, _SIDE).min(axis=1) + 1
    area = np.clip(height, 0, None) * np.clip(width, 0, None)
    fill = np.where(n_blocks > 0, n_blocks / np.maximum(area, 1), 0.0)

    X = np.column_stack(
        [
            n_blocks,
            abutting,
            diagonal,
            mean_b,
            max_b,
            outer,
            ab_boundary,
            sandwiched,
            crowded,
            _components(f),
            fill,
            _longest_run(f),
        ]
    ).astype(np.float64)
    return X


# -- metrics ---------------------------------------------------------------------------------


def log_loss(y: Any, p: Any, *, eps: float = 1e-12) -> float:
    """Mean negative log-likelihood of binary outcomes ``y`` under probabilities ``p``.

    ``-mean(y log p + (1 - y) log(1 - p))`` with ``p`` clipped to ``[eps, 1 - eps]``.
    """
    yy = np.asarray(y, dtype=np.float64)
    pp = np.clip(np.asarray(p, dtype=np.float64), eps, 1 - eps)
    if yy.shape != pp.shape or yy.ndim != 1 or yy.size == 0:
        raise ValueError("y and p must be non-empty 1-d arrays of one length")
    return float(-np.mean(yy * np.log(pp) + (1 - yy) * np.log1p(-pp)))


def roc_auc(y: Any, score: Any) -> float:
    """Area under the ROC curve: P(score of a random positive > a random negative), ties 1/2.

    Computed from average ranks (the Mann-Whitney U statistic), O(N log N).

    Raises
    ------
    ValueError
        When ``y`` holds a single class (the AUC is undefined).
    """
    yy = np.asarray(y).astype(bool)
    s = np.asarray(score, dtype=np.float64)
    if yy.shape != s.shape or yy.ndim != 1:
        raise ValueError("y and score must be 1-d arrays of one length")
    n_pos = int(yy.sum())
    n_neg = yy.size - n_pos
    if n_pos == 0 or n_neg == 0:
        raise ValueError("roc_auc needs both outcomes in y")
    _, inverse, counts = np.unique(s, return_inverse=True, return_counts=True)
    ends = np.cumsum(counts)
    avg_rank = ends - (counts - 1) / 2.0  # 1-based average rank of each distinct value
    ranks = avg_rank[inverse]
    u = ranks[yy].sum() - n_pos * (n_pos + 1) / 2.0
    return float(u / (n_pos * n_neg))


# -- models ----------------------------------------------------------------------------------


def _sigmoid(z: FloatArray) -> FloatArray:
    out: FloatArray = np.exp(-np.logaddexp(0.0, -z))
    return out


class L2LogisticRegression:
    """Binary logistic regression with an L2 penalty on the weights (not the intercept).

    Minimises ``sum_i log(1 + exp(-s_i (x_i w + b))) + alpha / 2 ||w||^2`` (``s_i = +-1``)
    by Newton's method with step halving; the objective is strictly convex for
    ``alpha > 0``.

    Parameters
    ----------
    alpha : float, default=1.0
        Penalty strength (> 0).
    max_iter : int, default=100
        Most Newton steps.
    tol : float, default=1e-10
        Stop when the largest gradient entry falls below ``tol`` times the sample count.

    Attributes
    ----------
    coef_ : ndarray of float, shape (F,)
    intercept_ : float
    n_iter_ : int
    """

    def __init__(self, alpha: float = 1.0, *, max_iter: int = 100, tol: float = 1e-10) -> None:
        self.alpha = alpha
        self.max_iter = max_iter
        self.tol = tol

    def _objective(self, X: FloatArray, y: FloatArray, w: FloatArray, b: float) -> float:
        z = X @ w + b
        nll = float(np.sum(np.logaddexp(0.0, z) - y * z))
        return nll + 0.5 * self.alpha * float(w @ w)

    def fit(self, X: Any, y: Any) -> L2LogisticRegression:
        """Fit on features ``X`` (N, F) and binary outcomes ``y`` (N,); returns self."""
        if not self.alpha > 0:
            raise ValueError("alpha must be > 0")
        Xa = np.asarray(X, dtype=np.float64)
        ya = np.asarray(y, dtype=np.float64)
        if Xa.ndim != 2 or ya.shape != (Xa.shape[0],) or Xa.shape[0] == 0:
            raise ValueError("X must be (N, F) and y (N,) with N > 0")
        if not np.all((ya == 0) | (ya == 1)):
            raise ValueError("y must hold 0/1 outcomes")
        n, k = Xa.shape
        A = np.column_stack([Xa, np.ones(n)])
        theta = np.zeros(k + 1)
        penalty = np.full(k + 1, self.alpha)
        penalty[-1] = 0.0
        obj = self._objective(Xa, ya, theta[:-1], 0.0)
        self.n_iter_ = 0
        for it in range(1, self.max_iter + 1):
            p = _sigmoid(A @ theta)
            grad = A.T @ (p - ya) + penalty * theta
            if float(np.abs(grad).max()) < self.tol * n:
                break
            hess = (A * (p * (1 - p))[:, None]).T @ A + np.diag(penalty + 1e-12)
            step = np.linalg.solve(hess, grad)
            t = 1.0
            while True:
                cand = theta - t * step
                new = self._objective(Xa, ya, cand[:-1], float(cand[-1]))
                if new <= obj + 1e-12 or t < 1e-8:
                    break
                t /= 2
            theta, obj = cand, new
            self.n_iter_ = it
        self.coef_: FloatArray = theta[:-1].copy()
        self.intercept_ = float(theta[-1])
        return self

    def decision_function(self, X: Any) -> FloatArray:
        """Log-odds of the positive class, shape (N,)."""
        out: FloatArray = np.asarray(X, dtype=np.float64) @ self.coef_ + self.intercept_
        return out

    def predict_proba(self, X: Any) -> FloatArray:
        """Class probabilities, shape (N, 2): column 1 is P(y = 1)."""
        p1 = _sigmoid(self.decision_function(X))
        out: FloatArray = np.column_stack([1 - p1, p1])
        return out


class LearnedDifficulty:
    """P(a build of the model fails), learned from build outcomes.

    :func:`grid_features` (the columns named in ``features``) -> standardisation (training
    mean and standard deviation) -> :class:`L2LogisticRegression`.

    Parameters
    ----------
    alpha : float, default=1.0
        L2 penalty on the standardised weights.
    features : tuple of str, default=FEATURES
        Which features to use.

    Attributes
    ----------
    mean_, scale_ : ndarray of float, shape (F,)
        Standardisation of the training features (scale 1 for a constant column).
    model_ : L2LogisticRegression
    """

    def __init__(self, alpha: float = 1.0, *, features: tuple[str, ...] = FEATURES) -> None:
        self.alpha = alpha
        self.features = features

    def _columns(self) -> list[int]:
        unknown = [f for f in self.features if f not in FEATURES]
        if unknown or not self.features:
            raise ValueError(f"unknown or no features: {unknown}; choose from {FEATURES}")
        return [FEATURES.index(f) for f in self.features]

    def _design(self, grids: Any) -> FloatArray:
        out: FloatArray = grid_features(grids)[:, self._columns()]
        return out

    def fit(self, grids: Any, failed: Any) -> LearnedDifficulty:
        """Fit on built models ``grids`` (N, 81) and outcomes ``failed`` (N,), 1 = failed."""
        X = self._design(grids)
        self.mean_: FloatArray = X.mean(axis=0)
        sd = X.std(axis=0)
        self.scale_: FloatArray = np.where(sd > 0, sd, 1.0)
        self.model_ = L2LogisticRegression(self.alpha).fit((X - self.mean_) / self.scale_, failed)
        return self

    def predict_proba(self, grids: Any) -> FloatArray:
        """(N, 2): column 1 is the predicted probability that building the model fails."""
        X = (self._design(grids) - self.mean_) / self.scale_
        return self.model_.predict_proba(X)

    def difficulty(self, grids: Any) -> FloatArray:
        """The learned difficulty in [0, 1] (P(failure)), shape (N,); lower is easier, as d."""
        out: FloatArray = self.predict_proba(grids)[:, 1]
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready parameters (for storing the model next to the hand-set weights)."""
        return {
            "alpha": self.alpha,
            "features": list(self.features),
            "mean": self.mean_.tolist(),
            "scale": self.scale_.tolist(),
            "coef": self.model_.coef_.tolist(),
            "intercept": self.model_.intercept_,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LearnedDifficulty:
        """Rebuild a fitted model from :meth:`to_dict`."""
        obj = cls(float(data["alpha"]), features=tuple(data["features"]))
        obj._columns()
        obj.mean_ = np.asarray(data["mean"], dtype=np.float64)
        obj.scale_ = np.asarray(data["scale"], dtype=np.float64)
        obj.model_ = L2LogisticRegression(obj.alpha)
        obj.model_.coef_ = np.asarray(data["coef"], dtype=np.float64)
        obj.model_.intercept_ = float(data["intercept"])
        obj.model_.n_iter_ = 0
        return obj


# -- evaluation ------------------------------------------------------------------------------


def _scores(y: FloatArray, p: FloatArray, rank_by: FloatArray | None = None) -> dict[str, float]:
    s = p if rank_by is None else rank_by
    has_both = 0 < y.sum() < y.size
    return {"log_loss": log_loss(y, p), "auc": roc_auc(y, s) if has_both else float("nan")}


def compare_difficulty(
    train_grids: Any,
    train_failed: Any,
    test_grids: Any,
    test_failed: Any,
    *,
    alpha: float = 1.0,
    w_n: float = 0.5,
    w_b: float = 0.5,
) -> dict[str, Any]:
    """Learned difficulty against the paper's hand-set d on held-out builds.

    Three predictors of failure are scored on the test builds: ``learned``
    (:class:`LearnedDifficulty` fitted on the training builds); ``hand_set`` (d with the
    weights ``w_n, w_b``: its AUC ranks by d itself; as d is not a probability, its
    log-loss uses ``sigmoid(a d + b)`` with a, b fitted on the training builds -- a
    monotone map, so the ranking is d's); and ``constant`` (the training failure rate,
    AUC 0.5). ``winner`` names the better of learned and hand-set by each metric (lower
    log-loss, higher AUC).

    Returns
    -------
    dict
        ``n_train, n_test, failure_rate_train, failure_rate_test``, ``learned``,
        ``hand_set`` and ``constant`` (each ``{"log_loss", "auc"}``), ``hand_set_map``
        (``{"a", "b"}``), ``winner`` (``{"log_loss", "auc"}``), ``coefficients`` (feature
        -> standardised weight) and ``model`` (:meth:`LearnedDifficulty.to_dict`).
    """
    y_tr = np.asarray(train_failed, dtype=np.float64)
    y_te = np.asarray(test_failed, dtype=np.float64)
    learned = LearnedDifficulty(alpha).fit(train_grids, y_tr)
    p_learned = learned.difficulty(test_grids)

    d_tr = hand_set_difficulty(train_grids, w_n=w_n, w_b=w_b)
    d_te = hand_set_difficulty(test_grids, w_n=w_n, w_b=w_b)
    calib = L2LogisticRegression(alpha=1e-6).fit(d_tr[:, None], y_tr)
    p_hand = calib.predict_proba(d_te[:, None])[:, 1]

    rate = float(np.clip(y_tr.mean(), 1e-6, 1 - 1e-6))
    const = np.full(y_te.shape, rate)

    res_l = _scores(y_te, p_learned)
    res_h = _scores(y_te, p_hand, rank_by=d_te)
    res_c = {"log_loss": log_loss(y_te, const), "auc": 0.5}
    auc_winner = (
        "learned"
        if res_l["auc"] > res_h["auc"]
        else "hand_set"
        if res_h["auc"] > res_l["auc"]
        else "tie"
    )
    return {
        "n_train": int(y_tr.size),
        "n_test": int(y_te.size),
        "failure_rate_train": float(y_tr.mean()),
        "failure_rate_test": float(y_te.mean()),
        "learned": res_l,
        "hand_set": res_h,
        "constant": res_c,
        "hand_set_map": {"a": float(calib.coef_[0]), "b": calib.intercept_},
        "winner": {
            "log_loss": "learned" if res_l["log_loss"] < res_h["log_loss"] else "hand_set",
            "auc": auc_winner,
        },
        "coefficients": dict(zip(learned.features, learned.model_.coef_.tolist(), strict=True)),
        "model": learned.to_dict(),
    }


def evaluate_outcomes(
    grids: Any,
    failed: Any,
    *,
    test_fraction: float = 0.3,
    n_splits: int = 1,
    random_state: int | None = 0,
    alpha: float = 1.0,
    w_n: float = 0.5,
    w_b: float = 0.5,
) -> dict[str, Any]:
    """:func:`compare_difficulty` on random train/test splits of builds ``grids`` (N, 81)
    with outcomes ``failed`` (N,).

    With ``n_splits == 1`` this is that split's comparison plus ``test_indices``. With more
    splits, ``learned``, ``hand_set`` and ``constant`` hold each metric's mean over the
    splits (NaN AUCs of single-outcome test sets skipped), ``winner`` is decided on those
    means, ``splits`` lists every split's scores, and ``model`` is fitted on all builds
    (the one a robot would use).
    """
    g = np.asarray(grids)
    y = np.asarray(failed)
    if g.shape[0] != y.shape[0] or not 0 < test_fraction < 1 or n_splits < 1:
        raise ValueError("one outcome per grid, 0 < test_fraction < 1 and n_splits >= 1")
    rng = np.random.default_rng(random_state)
    n_test = max(1, int(round(test_fraction * g.shape[0])))
    runs = []
    for _ in range(n_splits):
        order = rng.permutation(g.shape[0])
        test, train = order[:n_test], order[n_test:]
        out = compare_difficulty(
            g[train], y[train], g[test], y[test], alpha=alpha, w_n=w_n, w_b=w_b
        )
        out["test_indices"] = sorted(int(i) for i in test)
        runs.append(out)
    if n_splits == 1:
        return runs[0]
    names = ("learned", "hand_set", "constant")
    mean = {
        name: {m: float(np.nanmean([r[name][m] for r in runs])) for m in ("log_loss", "auc")}
        for name in names
    }
    learned, hand = mean["learned"], mean["hand_set"]
    full = LearnedDifficulty(alpha).fit(g, y)
    return {
        "n_splits": n_splits,
        "n_train": runs[0]["n_train"],
        "n_test": runs[0]["n_test"],
        "failure_rate": float(y.mean()),
        **mean,
        "winner": {
            "log_loss": "learned" if learned["log_loss"] < hand["log_loss"] else "hand_set",
            "auc": "learned"
            if learned["auc"] > hand["auc"]
            else "hand_set"
            if hand["auc"] > learned["auc"]
            else "tie",
        },
        "splits": [{name: r[name] for name in names} for r in runs],
        "coefficients": dict(zip(full.features, full.model_.coef_.tolist(), strict=True)),
        "model": full.to_dict(),
    }
