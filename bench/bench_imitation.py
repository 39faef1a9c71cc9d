"""Benchmark of the imitation core against its peers, all measured in this run (not a test).

    python bench/bench_imitation.py [--n-train 100000] [--quick]

1. Feature extraction: the batched ``extract_features`` (uint8, chunked) against a plain
   Python loop over grids, colours, window positions and cells (same counts checked).
2. Goal-model training at ``--n-train`` synthetic demonstrations, peak traced memory
   (``tracemalloc``: every numpy buffer and Python object allocated during the call) and
   time: the previous pipeline (dense int64 features, fitted twice: an 80 % probe for the
   held-out metrics and the full model, as ``robots.learning.training.fit_and_evaluate`` does; the
   previous ``GoalModel`` is reproduced below) against ``fit_and_evaluate`` with today's
   ``GoalModel`` and against one fit plus ``GoalModel.without`` for the held-out model.
3. Goal-model fit time against scikit-learn's ``MultinomialNB`` (one per colour on the
   kept feature columns, float64 input prepared outside its timer), same tables checked.
4. Candidate search: ``CandidatePool.query`` against the search path the platform ran per
   request (filter the class, ``rank`` three times, ``visual_distance``) on pools of 1k, 10k
   and 100k demonstrations (nine classes), user models from the asked class and from
   other classes, and the worst case of a single class holding every demonstration.
"""

from __future__ import annotations

import argparse
import sys
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repository root

from robots.imitation._grids import logsumexp  # noqa: E402
from robots.imitation.features import extract_features  # noqa: E402
from robots.imitation.goal_model import GoalModel  # noqa: E402
from robots.imitation.pool import CandidatePool  # noqa: E402
from robots.imitation.search import SCORES, difficulty, rank, visual_distance  # noqa: E402
from robots.imitation.synthetic import make_demonstrations  # noqa: E402
from robots.learning.training import TrainingSet, fit_and_evaluate  # noqa: E402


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


def best_time(fn: Callable[[], Any], repeat: int = 3) -> float:
    """Smallest wall time of ``repeat`` calls, in seconds."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def traced(fn: Callable[[], Any]) -> tuple[Any, float, float]:
    """``(result, seconds, peak MB)`` of one call under tracemalloc."""
    tracemalloc.start()
    start = time.perf_counter()
    try:
        result = fn()
        seconds = time.perf_counter() - start
        peak = tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()
    return result, seconds, peak


# ------------------------------------------------------------- the previous goal model
class PreviousGoalModel:
    """The previous fit and accuracy, kept for this comparison only.

    Dense ``(N, 4, 529)`` int64 features; per colour a float64 copy and one-hot products;
    inference on the whole batch at once, the likelihoods recomputed for each missing
    colour.
    """

    def __init__(self, alpha: float = 1.0) -> None:
        self.alpha = alpha

    @staticmethod
    def _log_normalise(counts: np.ndarray, alpha: float) -> np.ndarray:
        smoothed = counts + alpha
        return np.log(smoothed) - np.log(smoothed.sum(axis=-1, keepdims=True))

    @staticmethod
    def _onehot(labels: np.ndarray, vocab: np.ndarray) -> np.ndarray:
        out = np.zeros((labels.shape[0], vocab.shape[0]))
        out[np.arange(labels.shape[0]), np.searchsorted(vocab, labels)] = 1.0
        return out

    def fit(self, grids: Any, classes: Any, parts: Any) -> PreviousGoalModel:
        feats = extract_features(grids).astype(np.int64)
        y_c, y_p = np.asarray(classes, dtype=str), np.asarray(parts, dtype=str)
        self.classes_ = np.unique(y_c)
        onehot_c = self._onehot(y_c, self.classes_)
        self.class_log_prior_ = self._log_normalise(onehot_c.sum(axis=0), self.alpha)
        self.part_names_, self.part_log_prob_ = [], []
        self.kept_features_, self.feature_log_prob_ = [], []
        for k in range(4):
            names = np.unique(y_p[:, k])
            onehot_p = self._onehot(y_p[:, k], names)
            f_k = feats[:, k, :].astype(np.float64)
            kept = np.flatnonzero(f_k.sum(axis=0) > 0)
            self.part_names_.append(names)
            self.part_log_prob_.append(self._log_normalise(onehot_c.T @ onehot_p, self.alpha))
            self.kept_features_.append(kept)
            self.feature_log_prob_.append(
                self._log_normalise(onehot_p.T @ f_k[:, kept], self.alpha)
            )
        return self

    def _log_proba(self, feats: np.ndarray, missing: tuple[int, ...] = ()) -> dict[str, Any]:
        f = feats.astype(np.int64).astype(np.float64)
        lik = [f[:, k, self.kept_features_[k]] @ self.feature_log_prob_[k].T for k in range(4)]
        terms = [
            self.part_log_prob_[k][None] + (0 * lik[k] if k in missing else lik[k])[:, None, :]
            for k in range(4)
        ]
        messages = [logsumexp(t, axis=2) for t in terms]
        joint = self.class_log_prior_[None, :] + np.sum(messages, axis=0)
        evidence = logsumexp(joint, axis=1)[:, None]
        parts = [
            logsumexp((joint - messages[k])[:, :, None] + terms[k], axis=1) - evidence
            for k in range(4)
        ]
        return {"class": joint - evidence, "parts": parts}

    def accuracy(self, grids: Any, classes: Any, parts: Any) -> dict[str, Any]:
        feats = extract_features(grids).astype(np.int64)
        y_p = np.asarray(parts, dtype=str)
        proba = self._log_proba(feats)
        out: dict[str, Any] = {
            "class": float(np.mean(self.classes_[proba["class"].argmax(1)] == classes))
        }
        out["parts"] = [
            float(np.mean(self.part_names_[k][proba["parts"][k].argmax(1)] == y_p[:, k]))
            for k in range(4)
        ]
        out["missing"] = []
        for k in range(4):
            used = y_p[:, k] != ""
            pk = self._log_proba(feats, missing=(k,))["parts"][k]
            pred = self.part_names_[k][pk.argmax(1)]
            out["missing"].append(float(np.mean(pred[used] == y_p[used, k])))
        return out


def previous_fit_and_evaluate(data: TrainingSet) -> PreviousGoalModel:
    """``robots.learning.training.fit_and_evaluate``'s work with the previous model: two fits."""
    order = np.random.default_rng(0).permutation(len(data))
    n_test = max(1, round(0.2 * len(data)))
    test, train = order[:n_test], order[n_test:]
    probe = PreviousGoalModel().fit(data.grids[train], data.classes[train], data.parts[train])
    probe.accuracy(data.grids[test], data.classes[test], data.parts[test])
    return PreviousGoalModel().fit(data.grids, data.classes, data.parts)


def one_fit_and_evaluate(data: TrainingSet) -> GoalModel:
    """The same metrics with one fit: the held-out model is the full one minus the test."""
    order = np.random.default_rng(0).permutation(len(data))
    n_test = max(1, round(0.2 * len(data)))
    test = order[:n_test]
    model = GoalModel().fit(data.grids, data.classes, data.parts)
    probe = model.without(data.grids[test], data.classes[test], data.parts[test])
    probe.accuracy(data.grids[test], data.classes[test], data.parts[test])
    return model


def max_table_diff(a: Any, b: Any) -> float:
    diffs = [float(np.max(np.abs(a.class_log_prior_ - b.class_log_prior_)))]
    for k in range(4):
        assert np.array_equal(a.kept_features_[k], b.kept_features_[k])
        diffs.append(float(np.max(np.abs(a.feature_log_prob_[k] - b.feature_log_prob_[k]))))
        diffs.append(float(np.max(np.abs(a.part_log_prob_[k] - b.part_log_prob_[k]))))
    return max(diffs)


# ------------------------------------------------------------------------- sections
def bench_features(n_grids: int, n_loop: int) -> None:
    rng = np.random.default_rng(0)
    grids = np.where(rng.random((n_grids, 81)) < 0.4, rng.integers(1, 5, (n_grids, 81)), 0)
    same = np.array_equal(loop_features(grids[:n_loop]), extract_features(grids[:n_loop]))
    t_loop = best_time(lambda: loop_features(grids[:n_loop]), repeat=2) / n_loop
    start = time.perf_counter()
    extract_features(grids)
    t_first = (time.perf_counter() - start) / n_grids
    t_vec = best_time(lambda: extract_features(grids)) / n_grids
    as_uint8 = grids.astype(np.uint8)
    t_u8 = best_time(lambda: extract_features(as_uint8)) / n_grids
    print("1. feature extraction, (N, 4, 529) uint8")
    print(f"  python loop               : {1 / t_loop:12,.0f} grids/s  ({n_loop} grids)")
    print(f"  batched, int64 grids      : {1 / t_vec:12,.0f} grids/s  ({n_grids} grids, best of 3)")
    print(f"  batched, first call       : {1 / t_first:12,.0f} grids/s  (page faults included)")
    print(f"  batched, uint8 grids      : {1 / t_u8:12,.0f} grids/s")
    print(f"  ratio batched / loop      : {t_loop / t_vec:12,.1f} x   identical counts: {same}")


def bench_training(data: TrainingSet) -> None:
    n = len(data)
    print(f"\n2. goal-model training at {n:,} demonstrations (held-out split included)")
    new_model, t_new, m_new = traced(lambda: fit_and_evaluate(data)[0])
    one_model, t_one, m_one = traced(lambda: one_fit_and_evaluate(data))
    old_model, t_old, m_old = traced(lambda: previous_fit_and_evaluate(data))
    print(f"  previous (dense int64, 2 fits): peak {m_old:8.0f} MB  {t_old:6.2f} s")
    print(
        f"  fit_and_evaluate, new model   : peak {m_new:8.0f} MB  {t_new:6.2f} s"
        f"   {m_old / m_new:5.1f} x less memory, {t_old / t_new:4.1f} x faster"
    )
    print(
        f"  one fit + without(test)       : peak {m_one:8.0f} MB  {t_one:6.2f} s"
        f"   {m_old / m_one:5.1f} x less memory, {t_old / t_one:4.1f} x faster"
    )
    print(f"  max |table diff| previous vs new: {max_table_diff(old_model, new_model):.1e}")
    print(f"  max |table diff| one-fit vs new : {max_table_diff(one_model, new_model):.1e}")


def bench_fit_vs_sklearn(data: TrainingSet) -> None:
    from sklearn.naive_bayes import MultinomialNB

    grids, classes, parts = data.grids, data.classes, data.parts
    feats = extract_features(grids)
    model = GoalModel().fit(grids, classes, parts)
    xs = [feats[:, k, model.kept_features_[k]].astype(np.float64) for k in range(4)]

    def fit_sklearn() -> list[Any]:
        return [MultinomialNB(alpha=1.0).fit(xs[k], parts[:, k]) for k in range(4)]

    nbs = fit_sklearn()
    diff = max(
        float(np.max(np.abs(model.feature_log_prob_[k] - nbs[k].feature_log_prob_)))
        for k in range(4)
    )
    t_grids = best_time(lambda: GoalModel().fit(grids, classes, parts), repeat=2)
    t_feats = best_time(lambda: GoalModel().fit_features(feats, classes, parts), repeat=2)
    t_nb = best_time(fit_sklearn, repeat=2)
    print(f"\n3. goal-model fit vs 4 x MultinomialNB(alpha=1), {len(grids):,} demonstrations")
    print(f"  max |feature_log_prob_ diff|          : {diff:.1e}")
    print(
        f"  4 x MultinomialNB, float64 kept cols  : {t_nb * 1e3:9.1f} ms  (input prepared untimed)"
    )
    print(
        f"  GoalModel.fit_features, uint8 feats   : {t_feats * 1e3:9.1f} ms"
        f"   ratio {t_nb / t_feats:5.2f} x  (whole tree: prior, 4 part tables, pruning)"
    )
    print(
        f"  GoalModel.fit from grids              : {t_grids * 1e3:9.1f} ms"
        f"   ratio {t_nb / t_grids:5.2f} x  (feature extraction included)"
    )
    print("  (ratio > 1: ours is faster)")


def search_path(
    grids: np.ndarray, classes: np.ndarray, satisfaction: np.ndarray, z: np.ndarray, name: str
) -> int:
    """What ``robots.learning.services.candidates_find`` computed per request on loaded data."""
    rows = np.flatnonzero([c.strip().casefold() == name for c in classes.tolist()])
    x = grids[rows]
    rankings = {
        s: rank(x, s, z=z, satisfaction=satisfaction[rows], satisfaction_range=(0.0, 1.0))
        for s in SCORES
    }
    difficulty(x)
    visual_distance(x, z)
    return int(rows[rankings["vd"].order[0]])


def bench_pool(sizes: list[int], n_queries: int, data100: TrainingSet | None) -> None:
    print("\n4. candidate search per request: CandidatePool.query vs the search path")
    from threadpoolctl import threadpool_limits

    print("  median ms per request; search path with OpenBLAS's default threads and with one")
    print("  thread (pool.query always runs BLAS single-threaded); ratio = 1-thread path / pool")
    print(
        "   demos  class rows  z from   search   1 thread   pool.query   ratio"
        "   (build s, stored MB)"
    )
    rng = np.random.default_rng(1)
    cases: list[tuple[str, TrainingSet]] = []
    for size in sizes:
        if data100 is not None and size == len(data100):
            data = data100
        else:
            grids, classes, parts = make_demonstrations(max(1, size // 9), random_state=2)
            keys = tuple(f"demo-{i}" for i in range(len(grids)))
            data = TrainingSet(keys, grids, classes, parts)
        cases.append((f"{len(data):>6,}", data))
    if data100 is not None:
        one = np.full(len(data100), "tree")
        cases.append(
            (f"{len(data100):>6,}*", TrainingSet(data100.keys, data100.grids, one, data100.parts))
        )
    for label, data in cases:
        start = time.perf_counter()
        pool = CandidatePool.build(data.keys, data.grids, data.classes, data.parts)
        blob = pool.to_bytes()
        build = time.perf_counter() - start
        pool = CandidatePool.from_bytes(blob)
        sat = rng.random(len(pool))
        rows = pool.rows_of("tree")
        others = np.flatnonzero(data.classes != "tree")
        for origin, source in (("tree", rows), ("other", others)):
            if source.size == 0:
                continue
            zs = [data.grids[i] for i in rng.choice(source, n_queries)]
            t_pool, t_old, t_one = [], [], []
            for j, z in enumerate(zs):
                start = time.perf_counter()
                answer = pool.query(z, "tree", sat, satisfaction_range=(0.0, 1.0))
                t_pool.append(time.perf_counter() - start)
                # the slow path: fewer repetitions, at most ~2 s of it per line
                if j < max(3, n_queries // 4) and (not t_old or sum(t_old) + sum(t_one) < 2.0):
                    start = time.perf_counter()
                    best = search_path(data.grids, data.classes, sat, z, "tree")
                    t_old.append(time.perf_counter() - start)
                    with threadpool_limits(1, user_api="blas"):
                        start = time.perf_counter()
                        search_path(data.grids, data.classes, sat, z, "tree")
                        t_one.append(time.perf_counter() - start)
                    assert best == answer.candidates[2].row, "pool and search disagree"
            old, one, new = (np.median(t) * 1e3 for t in (t_old, t_one, t_pool))
            print(
                f"  {label}  {rows.size:>10,}  {origin:<6} {old:8.1f} {one:10.1f} {new:12.2f}"
                f"  {one / new:6.1f} x   ({build:.2f} s, {len(blob) / 1e6:.1f} MB)"
            )
    print("  * every demonstration in the asked class (the worst case for the ranking)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grids", type=int, default=20_000)
    parser.add_argument("--loop-grids", type=int, default=200)
    parser.add_argument("--n-train", type=int, default=100_000)
    parser.add_argument("--queries", type=int, default=12)
    parser.add_argument("--quick", action="store_true", help="10k demonstrations, fewer queries")
    args = parser.parse_args()
    if args.quick:
        args.n_train, args.queries, args.grids = 10_000, 6, 5_000
    started = time.perf_counter()
    bench_features(args.grids, args.loop_grids)
    grids, classes, parts = make_demonstrations(-(-args.n_train // 9), random_state=0)
    grids, classes, parts = grids[: args.n_train], classes[: args.n_train], parts[: args.n_train]
    data = TrainingSet(tuple(f"demo-{i}" for i in range(len(grids))), grids, classes, parts)
    bench_training(data)
    bench_fit_vs_sklearn(data)
    sizes = sorted({1_000, 10_000, args.n_train})
    bench_pool(sizes, args.queries, data)
    print(f"\n(total {time.perf_counter() - started:.0f} s)")


if __name__ == "__main__":
    main()
