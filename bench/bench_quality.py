"""Benchmark: vectorised Dawid–Skene against a plain-Python loop reference.

Run ``python bench/bench_quality.py [n_items]``. Both implementations use the same
initialisation, smoothing and iteration count; the script checks that their
posteriors agree and prints the loop/vectorised time ratio. Not a timed test.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from crowdplatform.quality.dawid_skene import DawidSkene  # noqa: E402
from tests.quality.dawid_skene_reference import loop_reference  # noqa: E402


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


def main() -> None:
    n_items = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    n_classes, n_iter, alpha = 4, 20, 0.01
    answers = synthetic(n_items, n_workers=50, n_classes=n_classes, per_item=5)

    start = time.perf_counter()
    model = DawidSkene(n_classes=n_classes, n_iter=n_iter, tol=0.0, smoothing=alpha).fit(answers)
    vectorised = time.perf_counter() - start

    start = time.perf_counter()
    reference, _ = loop_reference(answers, n_classes, n_iter, 0.0, alpha)
    loop = time.perf_counter() - start

    agree = np.allclose(model.posterior_, np.array(reference), atol=1e-8)
    print(f"answers={len(answers)} classes={n_classes} iterations={model.n_iter_}")
    print(
        f"vectorised {vectorised * 1e3:.1f} ms, loop {loop * 1e3:.1f} ms, same posterior: {agree}"
    )
    print(f"ratio loop/vectorised: {loop / vectorised:.1f}x")


if __name__ == "__main__":
    main()
