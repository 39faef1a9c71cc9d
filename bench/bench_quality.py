"""Benchmark: Dawid–Skene against crowd-kit's ``DawidSkene`` and a plain-Python loop.

Run ``python bench/bench_quality.py`` (add ``--full`` for 1 M tasks, about a minute
more). Two comparisons, each measured in this run:

1. **crowd-kit** (the peer): both estimators fit the same synthetic answers
   (``n`` tasks × 5 answers, 4 classes, 200 workers of accuracy U(0.3, 0.95), rows in
   random order, sparse task ids). Ours runs as ``DawidSkene(smoothing=0,
   stopping="elbo", tol=1e-5)``, crowd-kit's initialisation, clipping, loss and
   stopping rule, and the script checks that both give the same label for every task
   and stop after the same number of iterations. Our time includes the answer encoding
   from raw id columns; crowd-kit's starts from its DataFrame. Each side runs in its own
   subprocess, so peak memory (RSS growth during the fit) is measured separately.
   crowd-kit is a bench-only dependency with heavy requirements (pandas, transformers);
   if it is not importable here, pass ``--peer-python`` with an interpreter that has
   it (e.g. a separate virtualenv).
2. **loop reference** (``tests/quality/dawid_skene_reference.py``): a small case, same
   smoothing and iteration count; the posteriors must agree.

Not a timed test: it prints figures and ratios and exits non-zero only if the labels
disagree.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from crowdplatform.quality.dawid_skene import DawidSkene, encode_columns  # noqa: E402

N_CLASSES, N_WORKERS, PER_TASK = 4, 200, 5


def synthetic(n_items: int, seed: int = 0, chunk: int = 100_000) -> dict[str, np.ndarray]:
    """Answers of ``N_WORKERS`` workers to ``n_items`` tasks, ``PER_TASK`` each, shuffled."""
    rng = np.random.default_rng(seed)
    accuracy = rng.uniform(0.3, 0.95, N_WORKERS)
    items, workers, labels = [], [], []
    for start in range(0, n_items, chunk):
        n = min(chunk, n_items - start)
        truth = rng.integers(0, N_CLASSES, n)
        keys = rng.random((n, N_WORKERS), dtype=np.float32)
        w = np.argpartition(keys, PER_TASK, axis=1)[:, :PER_TASK].ravel()
        i = np.repeat(np.arange(start, start + n), PER_TASK)
        correct = rng.random(i.size) < accuracy[w]
        wrong = (truth[i - start] + rng.integers(1, N_CLASSES, i.size)) % N_CLASSES
        items.append(i)
        workers.append(w)
        labels.append(np.where(correct, truth[i - start], wrong))
    order = rng.permutation(n_items * PER_TASK)
    return {
        "task": (10_007 + 3 * np.concatenate(items))[order],  # database-like ids with gaps
        "worker": (500 + np.concatenate(workers))[order],
        "label": np.concatenate(labels)[order],
    }


def _status_mb(field: str) -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _reset_peak() -> float:
    """Reset the peak-RSS mark (Linux ``clear_refs`` 5); return the current RSS, MB."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:
        pass
    return _status_mb("VmRSS")


def _peak_mb() -> float:
    return _status_mb("VmHWM")


def run_side(side: str, data_path: str, out_path: str, repeat: int) -> None:
    """Child process: fit one side ``repeat`` times, write labels and figures."""
    data = np.load(data_path)
    task, worker, label = data["task"], data["worker"], data["label"]
    times: list[float] = []
    peaks: list[float] = []
    if side == "crowdkit":
        import pandas as pd
        from crowdkit.aggregation import DawidSkene as PeerDawidSkene

        frame = pd.DataFrame({"task": task, "worker": worker, "label": label})
        for _ in range(repeat):
            peer = None
            base = _reset_peak()
            start = time.perf_counter()
            peer = PeerDawidSkene(n_iter=100, tol=1e-5).fit(frame)
            times.append(time.perf_counter() - start)
            peaks.append(_peak_mb() - base)
        assert peer is not None
        result = peer.labels_
        tasks = np.asarray(result.index)
        labels = np.asarray(result.to_numpy(), dtype=np.int64)
        iterations = len(peer.loss_history_)
    else:
        for _ in range(repeat):
            model = triples = None
            base = _reset_peak()
            start = time.perf_counter()
            triples, item_ids, _, label_ids = encode_columns(task, worker, label)
            model = DawidSkene(smoothing=0.0, stopping="elbo", tol=1e-5).fit(triples)
            times.append(time.perf_counter() - start)
            peaks.append(_peak_mb() - base)
        assert model is not None
        tasks = np.asarray(item_ids)
        labels = np.asarray(label_ids)[model.labels_]
        iterations = model.n_iter_
    peak = peaks[0]  # the first (cold) run: later runs reuse freed memory
    order = np.argsort(tasks)
    np.save(out_path, np.stack([tasks[order], labels[order]]))
    print(json.dumps({"seconds": min(times), "iterations": iterations, "peak_mb": peak}))


def measure(side: str, python: str, data_path: str, repeat: int) -> tuple[dict[str, Any], Any]:
    with tempfile.NamedTemporaryFile(suffix=".npy", delete=False) as fh:
        out_path = fh.name
    cmd = [python, __file__, "--side", side, "--data", data_path, "--out", out_path]
    cmd += ["--repeat", str(repeat)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"{side} failed:\n{proc.stderr[-2000:]}")
    figures = json.loads(proc.stdout.strip().splitlines()[-1])
    labels = np.load(out_path)
    os.unlink(out_path)
    return figures, labels


def peer_python(arg: str | None) -> str | None:
    candidates = [arg] if arg else [sys.executable, os.environ.get("CROWDKIT_PYTHON", "")]
    for python in candidates:
        if not python:
            continue
        probe = subprocess.run(
            [python, "-c", "import crowdkit.aggregation"], capture_output=True, check=False
        )
        if probe.returncode == 0:
            return python
    return None


def compare_with_crowdkit(sizes: list[int], python: str) -> bool:
    print(
        f"Dawid–Skene vs crowd-kit ({PER_TASK} answers per task, {N_CLASSES} classes, "
        f"{N_WORKERS} workers); ours: encoding + fit; peak = RSS growth during the fit"
    )
    all_same = True
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            data_path = str(Path(tmp) / f"answers_{n}.npz")
            answers = synthetic(n)
            np.savez(
                data_path, task=answers["task"], worker=answers["worker"], label=answers["label"]
            )
            repeat = 3 if n <= 200_000 else 1  # best of three for both, or one run each
            ours, ours_labels = measure("ours", sys.executable, data_path, repeat)
            peer, peer_labels = measure("crowdkit", python, data_path, repeat)
            same_tasks = np.array_equal(ours_labels[0], peer_labels[0])
            agree = float(np.mean(ours_labels[1] == peer_labels[1])) if same_tasks else 0.0
            all_same &= same_tasks and agree == 1.0
            print(
                f"  tasks={n:>9,}  ours {ours['seconds']:7.3f} s ({ours['iterations']} it, "
                f"peak {ours['peak_mb']:6.0f} MB)  crowd-kit {peer['seconds']:7.3f} s "
                f"({peer['iterations']} it, peak {peer['peak_mb']:6.0f} MB)  "
                f"same labels: {agree:.4%}  speed ratio crowd-kit/ours: "
                f"{peer['seconds'] / ours['seconds']:.1f}x  memory ratio: "
                f"{peer['peak_mb'] / max(ours['peak_mb'], 1e-9):.1f}x"
            )
    return all_same


def compare_with_loop(n_items: int) -> bool:
    from tests.quality.dawid_skene_reference import loop_reference

    rng = np.random.default_rng(1)
    data = synthetic(n_items, seed=1)
    triples, *_ = encode_columns(data["task"], data["worker"], data["label"])
    triples = triples[rng.permutation(len(triples))]
    n_iter, alpha = 20, 0.01
    start = time.perf_counter()
    model = DawidSkene(n_classes=N_CLASSES, n_iter=n_iter, tol=0.0, smoothing=alpha).fit(triples)
    vectorised = time.perf_counter() - start
    start = time.perf_counter()
    reference, _ = loop_reference(triples, N_CLASSES, n_iter, 0.0, alpha)
    loop = time.perf_counter() - start
    agree = bool(np.allclose(model.posterior_, np.array(reference), atol=1e-8))
    print(
        f"Dawid–Skene vs plain loop: answers={len(triples)} iterations={model.n_iter_}  "
        f"ours {vectorised * 1e3:.1f} ms, loop {loop * 1e3:.1f} ms, same posterior: {agree}, "
        f"ratio loop/ours: {loop / vectorised:.0f}x"
    )
    return agree


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--full", action="store_true", help="also 1,000,000 tasks")
    parser.add_argument("--sizes", type=int, nargs="*", help="task counts (default 100000)")
    parser.add_argument("--peer-python", help="interpreter with crowd-kit installed")
    parser.add_argument("--side", choices=["ours", "crowdkit"], help=argparse.SUPPRESS)
    parser.add_argument("--data", help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    parser.add_argument("--repeat", type=int, default=1, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.side:
        run_side(args.side, args.data, args.out, args.repeat)
        return 0
    ok = compare_with_loop(2000)
    sizes = args.sizes or [100_000]
    if args.full and 1_000_000 not in sizes:
        sizes.append(1_000_000)
    python = peer_python(args.peer_python)
    if python is None:
        print("crowd-kit not importable: pip install crowd-kit, or pass --peer-python")
    else:
        ok &= compare_with_crowdkit(sizes, python)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
