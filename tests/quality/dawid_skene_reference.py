"""A slow, obviously correct Dawid–Skene: EM with Python loops over answers.

The reference the vectorised ``crowdplatform.quality.dawid_skene`` is tested against
(tests/quality/test_dawid_skene.py) and timed against (bench/bench_quality.py).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

IntArray = npt.NDArray[np.int64]


def loop_reference(
    answers: IntArray, n_classes: int, n_iter: int, tol: float, alpha: float
) -> tuple[list[list[float]], list[list[list[float]]]]:
    """Plain-Python Dawid–Skene with the same initialisation, smoothing and stop rule."""
    n_i = int(answers[:, 0].max()) + 1
    n_w = int(answers[:, 1].max()) + 1
    rows = [tuple(int(v) for v in r) for r in answers]
    post = [[0.0] * n_classes for _ in range(n_i)]
    for i, _, lab in rows:
        post[i][lab] += 1
    for i in range(n_i):
        s = sum(post[i])
        post[i] = [v / s for v in post[i]] if s else [1 / n_classes] * n_classes
    answered = {i for i, _, _ in rows}
    old = -math.inf
    conf: list[list[list[float]]] = []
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
        if improvement < tol:
            break
    return post, conf
