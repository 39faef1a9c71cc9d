"""Benchmark of the imitation core against plain Python and scikit-learn (not a test).

    python bench/bench_imitation.py [--grids 5000] [--n-per-class 100] [--alpha 1.0]

1. Feature extraction: the vectorised ``extract_features`` against a straightforward
   Python loop over grids, colours, window positions and cells (same counts checked).
2. The per-colour part sub-problem of the goal model -- the features of colour k against
   that colour's part labels -- against scikit-learn's ``MultinomialNB(alpha)`` fitted on
   the same kept feature columns: the same log probabilities (max abs difference) and the
   speed ratio of fitting and of inference, all measured in this run on synthetic data.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repository root

from robots.imitation.features import extract_features  # noqa: E402
from robots.imitation.goal_model import GoalModel  # noqa: E402
from robots.imitation.synthetic import make_demonstrations  # noqa: E402


def loop_features(grids: np.ndarray) -> np.ndarray:
    """The obvious version: every grid, colour, window position and cell in Python."""
    out = np.zeros((len(grids), 4, 529), dtype=np.int64)
    for i, flat in enumerate(grids.tolist()):
        rows = [flat[r * 9 : r * 9 + 9] for r in range(9)]
        for k in range(4):
            colour = k + 1
            out[i, k, 0] = sum(v == colour for v in flat)
            for n, offset in ((2, 1), (3, 17)):
                for top in range(10 - n):
                    for left in range(10 - n):
                        code = 0
                        for r in range(n):
                            for c in range(n):
                                if rows[top + r][left + c] == colour:
                                    code += 1 << (r * n + c)
                        out[i, k, offset + code] += 1
    return out


def best_time(fn: Callable[[], Any], repeat: int = 5) -> float:
    """Smallest wall time of ``repeat`` calls, in seconds."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def bench_features(n_grids: int, n_loop: int) -> None:
    rng = np.random.default_rng(0)
    grids = np.where(rng.random((n_grids, 81)) < 0.4, rng.integers(1, 5, (n_grids, 81)), 0)
    same = np.array_equal(loop_features(grids[:n_loop]), extract_features(grids[:n_loop]))
    t_loop = best_time(lambda: loop_features(grids[:n_loop]), repeat=2) / n_loop
    t_vec = best_time(lambda: extract_features(grids), repeat=3) / n_grids
    print("feature extraction (N, 4, 529)")
    print(f"  python loop : {1 / t_loop:12,.0f} grids/s  ({n_loop} grids)")
    print(f"  vectorised  : {1 / t_vec:12,.0f} grids/s  ({n_grids} grids)")
    print(f"  ratio       : {t_loop / t_vec:12,.1f} x faster   identical counts: {same}")


def bench_goal_model(n_per_class: int, alpha: float) -> None:
    from sklearn.naive_bayes import MultinomialNB

    grids, classes, parts = make_demonstrations(n_per_class, random_state=0)
    feats = extract_features(grids)
    model = GoalModel(alpha=alpha).fit_features(feats, classes, parts)
    xs = [feats[:, k, model.kept_features_[k]] for k in range(4)]  # sliced outside timers

    def fit_sklearn() -> list[Any]:
        return [MultinomialNB(alpha=alpha).fit(xs[k], parts[:, k]) for k in range(4)]

    nbs = fit_sklearn()
    diff_table = max(
        float(np.max(np.abs(model.feature_log_prob_[k] - nbs[k].feature_log_prob_)))
        for k in range(4)
    )
    lik = model.feature_log_likelihood(feats)
    diff_joint = diff_post = 0.0
    for k in range(4):
        # MultinomialNB's prior is the empirical part frequency; add it to our likelihood
        prior = np.log(np.mean(parts[:, k][:, None] == model.part_names_[k][None, :], axis=0))
        joint = lik[k] + prior
        post = joint - np.log(np.sum(np.exp(joint - joint.max(1, keepdims=True)), 1))[:, None]
        post -= joint.max(1, keepdims=True)
        diff_joint = max(
            diff_joint, float(np.max(np.abs(joint - nbs[k].predict_joint_log_proba(xs[k]))))
        )
        diff_post = max(diff_post, float(np.max(np.abs(post - nbs[k].predict_log_proba(xs[k])))))

    t_fit_ours = best_time(lambda: GoalModel(alpha=alpha).fit_features(feats, classes, parts))
    t_fit_nb = best_time(fit_sklearn)
    t_lik_ours = best_time(lambda: model.feature_log_likelihood(feats))
    t_lik_nb = best_time(lambda: [nbs[k].predict_joint_log_proba(xs[k]) for k in range(4)])
    t_tree = best_time(lambda: model.predict_proba_features(feats))
    t_nb_proba = best_time(lambda: [nbs[k].predict_log_proba(xs[k]) for k in range(4)])

    n = len(grids)
    kept = [len(k) for k in model.kept_features_]
    print(f"\ngoal model vs MultinomialNB(alpha={alpha:g}), synthetic data: {n} demonstrations,")
    print(
        f"  kept features per colour {kept}, part names per colour "
        f"{[len(p) for p in model.part_names_]}"
    )
    print(f"  max |feature_log_prob_ diff|           : {diff_table:.2e}")
    print(f"  max |joint log-likelihood diff|        : {diff_joint:.2e}")
    print(f"  max |posterior log P(p_k | f_k) diff|  : {diff_post:.2e}")
    print(f"  fit   ours (whole tree, 4 colours)     : {t_fit_ours * 1e3:8.2f} ms")
    print(
        f"  fit   4 x MultinomialNB                : {t_fit_nb * 1e3:8.2f} ms"
        f"   ratio {t_fit_nb / t_fit_ours:5.2f} x"
    )
    print(f"  infer ours log P(f_k | p_k), 4 colours : {t_lik_ours * 1e3:8.2f} ms")
    print(
        f"  infer 4 x predict_joint_log_proba      : {t_lik_nb * 1e3:8.2f} ms"
        f"   ratio {t_lik_nb / t_lik_ours:5.2f} x"
    )
    print(f"  infer ours exact tree marginals        : {t_tree * 1e3:8.2f} ms")
    print(
        f"  infer 4 x predict_log_proba            : {t_nb_proba * 1e3:8.2f} ms"
        f"   ratio {t_nb_proba / t_tree:5.2f} x"
    )
    print("  (ratio > 1: ours is faster; the tree marginals also couple the colours via the class)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grids", type=int, default=5000)
    parser.add_argument("--loop-grids", type=int, default=200)
    parser.add_argument("--n-per-class", type=int, default=100)
    parser.add_argument("--alpha", type=float, default=1.0)
    args = parser.parse_args()
    bench_features(args.grids, args.loop_grids)
    bench_goal_model(args.n_per_class, args.alpha)


if __name__ == "__main__":
    main()
