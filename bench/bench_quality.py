"""Benchmark: vectorised Dawid–Skene against a plain-Python loop reference.

Run ``python bench/bench_quality.py [n_items]``. Both implementations use the same
initialisation, smoothing and iteration count; the script checks that their
posteriors agree and prints the loop/vectorised time ratio. Not a timed test.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from crowdplatform.quality.dawid_skene import DawidSkene  # noqa: E402


def synthetic(
    n_items: int, n_workers: int, n_classes: int, per_item: int, seed: int = 0
) -> np.ndarray:
    rng = np.random.default_rng(seed)
    truth = rng.integers(0, n_classes, n_items)
    accuracy = rng.uniform(1 / n_classes, 0.95, n_workers)
    workers = np.argsort(rng.random((n_items, n_workers)), axis=1)[:, :per_item]
    items = np.repeat(np.arange(n_items), per_item)
    workers = workers.ravel()
    correct = rng.random(items.size) < accuracy[workers]
    wrong = (truth[items] + rng.integers(1, n_classes, items.size)) % n_classes
    labels = np.where(correct, truth[items], wrong)
    return np.stack([items, workers, labels], axis=1)


def loop_dawid_skene(
    answers: np.ndarray, n_classes: int, n_iter: int, alpha: float
) -> list[list[float]]:
    """Textbook EM with Python loops over answers (same rules as DawidSkene, tol=0)."""
    rows = [(int(i), int(w), int(lab)) for i, w, lab in answers]
    n_i = max(r[0] for r in rows) + 1
    n_w = max(r[1] for r in rows) + 1
    post = [[0.0] * n_classes for _ in range(n_i)]
    for i, _, lab in rows:
        post[i][lab] += 1
    post = [[v / sum(p) for v in p] if sum(p) else [1 / n_classes] * n_classes for p in post]
    answered = {r[0] for r in rows}
    old = -math.inf
    for _ in range(n_iter):
        pc = [alpha + sum(post[i][k] for i in answered) for k in range(n_classes)]
        prior = [v / sum(pc) for v in pc]
        cells = [[[alpha] * n_classes for _ in range(n_classes)] for _ in range(n_w)]
        for i, w, lab in rows:
            for k in range(n_classes):
                cells[w][k][lab] += post[i][k]
        conf = [[[v / sum(row) for v in row] for row in cw] for cw in cells]
        logp = [[math.log(prior[k]) for k in range(n_classes)] for _ in range(n_i)]
        for i, w, lab in rows:
            for k in range(n_classes):
                logp[i][k] += math.log(conf[w][k][lab])
        ll = 0.0
        for i in range(n_i):
            top = max(logp[i])
            z = top + math.log(sum(math.exp(v - top) for v in logp[i]))
            post[i] = [math.exp(v - z) for v in logp[i]]
            ll += z if i in answered else 0.0
        improvement = (ll - old) / len(rows)
        old = ll
        if improvement < 0.0:
            break
    return post


def main() -> None:
    n_items = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    n_classes, n_iter, alpha = 4, 20, 0.01
    answers = synthetic(n_items, n_workers=50, n_classes=n_classes, per_item=5)

    start = time.perf_counter()
    model = DawidSkene(n_classes=n_classes, n_iter=n_iter, tol=0.0, smoothing=alpha).fit(answers)
    vectorised = time.perf_counter() - start

    start = time.perf_counter()
    reference = loop_dawid_skene(answers, n_classes, n_iter, alpha)
    loop = time.perf_counter() - start

    agree = np.allclose(model.posterior_, np.array(reference), atol=1e-8)
    print(f"answers={len(answers)} classes={n_classes} iterations={model.n_iter_}")
    print(
        f"vectorised {vectorised * 1e3:.1f} ms, loop {loop * 1e3:.1f} ms, same posterior: {agree}"
    )
    print(f"ratio loop/vectorised: {loop / vectorised:.1f}x")


if __name__ == "__main__":
    main()
