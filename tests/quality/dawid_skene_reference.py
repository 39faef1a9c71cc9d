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


CLIP = 1e-10


def loop_reference_elbo(
    answers: IntArray,
    n_classes: int,
    n_iter: int,
    tol: float,
    known: dict[int, int] | None = None,
    initial: list[list[list[float]]] | None = None,
    strategy: str = "addition",
) -> tuple[list[list[float]], list[list[list[float]]], int, list[float]]:
    """Plain-Python unsmoothed Dawid–Skene with the ELBO stopping rule.

    Initial posterior: the majority-vote shares (known items one-hot); M-step: a
    worker's counts for the labels they gave, clipped below at ``CLIP``, 0 for labels
    they never gave, normalised per true class; the prior is the mean posterior. Then
    E, M and the evidence lower bound per answer,
    ``(Σ_answers Σ_k T (log π + log max(prior, CLIP)) + Σ_i Σ_k -T' log T') / n``
    with ``T' = max(T, CLIP)``, until it improves by less than ``tol``.
    ``initial[w][k][l]`` are prior counts for the first M-step ("addition": added;
    "assign": replace the counts of workers whose matrix is not all zero).
    Returns the posterior, the confusion matrices ``[w][k][l]``, the iterations and the
    ELBO per answer of each iteration.
    """
    known = known or {}
    n_i = int(answers[:, 0].max()) + 1
    n_w = int(answers[:, 1].max()) + 1
    rows = [tuple(int(v) for v in r) for r in answers]
    answered = sorted({i for i, _, _ in rows})
    post = [[0.0] * n_classes for _ in range(n_i)]
    for i, _, lab in rows:
        post[i][lab] += 1
    for i in answered:
        s = sum(post[i])
        post[i] = [v / s for v in post[i]]

    def clamp() -> None:
        for i, k in known.items():
            post[i] = [1.0 if c == k else 0.0 for c in range(n_classes)]

    def m_step(first: bool) -> tuple[list[float], list[list[list[float]]]]:
        prior = [sum(post[i][k] for i in answered) / len(answered) for k in range(n_classes)]
        cells = [[[0.0] * n_classes for _ in range(n_classes)] for _ in range(n_w)]
        seen = [[False] * n_classes for _ in range(n_w)]
        for i, w, lab in rows:
            seen[w][lab] = True
            for k in range(n_classes):
                cells[w][k][lab] += post[i][k]
        if first and initial is not None:
            for w in range(n_w):
                has = any(v > 0 for row in initial[w] for v in row)
                for k in range(n_classes):
                    for lab in range(n_classes):
                        if strategy == "assign" and has:
                            cells[w][k][lab] = initial[w][k][lab]
                        elif strategy == "addition":
                            cells[w][k][lab] += initial[w][k][lab]
                        if initial[w][k][lab] > 0:
                            seen[w][lab] = True
        conf = []
        for w in range(n_w):
            clipped = [
                [max(cells[w][k][lab], CLIP) if seen[w][lab] else 0.0 for lab in range(n_classes)]
                for k in range(n_classes)
            ]
            conf.append([[v / sum(row) for v in row] for row in clipped])
        return prior, conf

    clamp()
    prior, conf = m_step(True)
    old = -math.inf
    iterations = 0
    history: list[float] = []
    for _ in range(n_iter):
        iterations += 1
        for i in answered:
            logp = [math.log(max(prior[k], CLIP)) for k in range(n_classes)]
            for j, w, lab in rows:
                if j == i:
                    for k in range(n_classes):
                        logp[k] += math.log(conf[w][k][lab])
            top = max(logp)
            z = sum(math.exp(v - top) for v in logp)
            post[i] = [math.exp(v - top) / z for v in logp]
        clamp()
        prior, conf = m_step(False)
        joint = 0.0
        for i, w, lab in rows:
            for k in range(n_classes):
                joint += post[i][k] * (math.log(conf[w][k][lab]) + math.log(max(prior[k], CLIP)))
        entropy = 0.0
        for i in answered:
            for k in range(n_classes):
                t = max(post[i][k], CLIP)
                entropy -= t * math.log(t)
        new = (joint + entropy) / len(rows)
        history.append(new)
        if new - old < tol:
            break
        old = new
    return post, conf, iterations, history
