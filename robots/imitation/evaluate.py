"""Goal-inference learning curves on synthetic demonstrations (seed 000, section V-C, Fig. 7).

Run ``python -m robots.imitation.evaluate``: it draws synthetic demonstrations
(:mod:`robots.imitation.synthetic`), and for each of ``--splits`` random 80/20 train/test
splits trains a :class:`~robots.imitation.goal_model.GoalModel` on the first n training
demonstrations for every n in ``--sizes``, then scores the test split:

* ``class`` and each colour's part: accuracy of the most probable marginal value;
* ``all four``: the four part names right at once;
* ``missing``: each used colour (part name not ``""``) in turn hidden from the model and its
  part name predicted from the others, pooled over the four colours.

It prints mean +- standard deviation over the splits and writes the curves to the PNG
given by ``--out`` (default ``var/imitation_eval.png``).

``--generator`` picks the demonstrations: ``simple`` (two templates per class, the
default) or ``procedural`` (:mod:`robots.sim.crowd_demos`, a simulated crowd; with
``--specified partial`` the part names are the crowd's free text). The table ends with a
``ceiling`` row and the plot with dotted lines: the accuracy the labels' noise allows
(:func:`robots.sim.crowd_demos.accuracy_ceiling`, the Bayes-optimal predictor that knows
what generated each demonstration). ``--quick`` runs small settings in seconds. Progress (fits done, elapsed and
remaining time) goes to stderr, one rewritten line on a terminal, a line per tenth
otherwise; ``--no-progress`` turns it off.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from robots.imitation._grids import COLOURS, FloatArray
from robots.imitation.features import extract_features
from robots.imitation.goal_model import GoalModel
from robots.imitation.synthetic import CLASSES, GENERATORS, generate

__all__ = [
    "METRICS",
    "MISSING_BY_COLOUR",
    "ProgressLine",
    "format_table",
    "learning_curves",
    "main",
    "plot_curves",
]

#: Metric names, in table order.
METRICS = ("class", *COLOURS, "all four", "missing")
#: Extra curves: the missing-part accuracy of each colour alone (plotted, not tabled).
MISSING_BY_COLOUR = tuple(f"missing {colour}" for colour in COLOURS)
_LINE_COLOURS = {"class": "black", "all four": "grey", "missing": "black"}
_LINE_COLOURS.update({c: c for c in COLOURS} | {f"missing {c}": c for c in COLOURS})
_LINE_COLOURS["yellow"] = _LINE_COLOURS["missing yellow"] = "goldenrod"
DEFAULT_SIZES = (25, 50, 100, 200, 400, 800)
#: ``--quick``: demonstrations per class, training sizes and splits.
QUICK_N_PER_CLASS, QUICK_SIZES, QUICK_SPLITS = 40, (25, 50, 100, 200), 3


class ProgressLine:
    """A minimal progress display: ``label: done/total (pct) elapsed, ~remaining``.

    On a terminal the line is rewritten in place; otherwise (a log file, a pipe) a line is
    written at every tenth of the work, so logs stay short.

    Parameters
    ----------
    total : int
        Units of work.
    label : str
        What is being counted.
    stream : text stream, default=sys.stderr
    """

    def __init__(self, total: int, label: str, stream: TextIO | None = None) -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self._start = time.perf_counter()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_tenth = -1

    def __call__(self, done: int, total: int | None = None) -> None:
        """Report ``done`` units finished (``total`` may correct the total)."""
        if total is not None:
            self.total = max(int(total), 1)
        elapsed = time.perf_counter() - self._start
        left = elapsed / done * (self.total - done) if done else float("nan")
        text = (
            f"{self.label}: {done}/{self.total} ({100 * done / self.total:3.0f} %) "
            f"{elapsed:6.1f} s, ~{left:.0f} s left"
        )
        if self._tty:
            self.stream.write("\r" + text + ("\n" if done >= self.total else ""))
        elif (tenth := 10 * done // self.total) > self._last_tenth:
            self._last_tenth = tenth
            self.stream.write(text + "\n")
        self.stream.flush()


def learning_curves(
    features: Any,
    classes: Any,
    parts: Any,
    sizes: Sequence[int],
    *,
    n_splits: int = 10,
    test_size: float = 0.2,
    alpha: float = 1.0,
    random_state: int | None = 0,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Accuracy of the goal model against training-set size over random splits.

    Parameters
    ----------
    features : array-like of int, shape (N, 4, 529)
        Precomputed features (:func:`robots.imitation.features.extract_features`).
    classes : array-like of str, shape (N,)
    parts : array-like of str, shape (N, 4)
    sizes : sequence of int
        Training-set sizes; sizes above the training split are dropped.
    n_splits : int, default=10
        Random train/test splits.
    test_size : float, default=0.2
        Test fraction of each split.
    alpha : float, default=1.0
        Smoothing of the goal model.
    random_state : int or None, default=0
    progress : callable, optional
        Called as ``progress(done, total)`` after every fit (``total`` = splits x sizes),
        e.g. a :class:`ProgressLine`.

    Returns
    -------
    dict
        ``"sizes"``: ndarray (S,) of the sizes used; ``"scores"``: dict metric name ->
        ndarray (n_splits, S) of accuracies, for every name in :data:`METRICS` and
        :data:`MISSING_BY_COLOUR` (NaN where the test split never uses that colour).
    """
    feats = np.asarray(features)
    y_c = np.asarray(classes, dtype=str)
    y_p = np.asarray(parts, dtype=str)
    n = feats.shape[0]
    n_test = max(1, round(test_size * n))
    n_train = n - n_test
    used = np.array(sorted({int(s) for s in sizes if 0 < int(s) <= n_train}), dtype=np.int64)
    if used.size == 0:
        raise ValueError(f"no training size in {list(sizes)} fits {n_train} training samples")
    rng = np.random.default_rng(random_state)
    names = METRICS + MISSING_BY_COLOUR
    scores = {name: np.full((n_splits, used.size), np.nan) for name in names}
    total = n_splits * int(used.size)
    for split in range(n_splits):
        perm = rng.permutation(n)
        test, train = perm[:n_test], perm[n_test:]
        for j, size in enumerate(used):
            idx = train[:size]
            model = GoalModel(alpha=alpha).fit_features(feats[idx], y_c[idx], y_p[idx])
            acc = model.accuracy_features(feats[test], y_c[test], y_p[test])
            scores["class"][split, j] = acc["class"]
            for k, colour in enumerate(COLOURS):
                scores[colour][split, j] = acc["parts"][k]
                scores[f"missing {colour}"][split, j] = acc["missing"][k]
            scores["all four"][split, j] = acc["all_four"]
            n_used = (y_p[test] != "").sum(axis=0)
            hits = np.nan_to_num(np.asarray(acc["missing"])) * n_used
            scores["missing"][split, j] = hits.sum() / max(int(n_used.sum()), 1)
            if progress is not None:
                progress(split * int(used.size) + j + 1, total)
    return {"sizes": used, "scores": scores}


def format_table(curves: dict[str, Any], ceiling: dict[str, float] | None = None) -> str:
    """The learning curves as a text table, ``mean±sd`` per metric and training size.

    With ``ceiling`` (metric -> accuracy, :func:`robots.sim.crowd_demos.accuracy_ceiling`)
    a last row ``ceiling`` gives the accuracy the labels' noise allows.
    """
    width = 12
    lines = ["train".rjust(6) + "".join(f"  {name:<{width}}" for name in METRICS)]
    for j, size in enumerate(curves["sizes"]):
        cells = []
        for name in METRICS:
            column: FloatArray = curves["scores"][name][:, j]
            cells.append(f"  {f'{np.mean(column):.3f}±{np.std(column):.3f}':<{width}}")
        lines.append(f"{int(size):>6}" + "".join(cells))
    if ceiling is not None:
        lines.append("ceiling" + "".join(f" {ceiling[name]:<{width + 1}.3f}" for name in METRICS))
    return "\n".join(lines)


def plot_curves(
    curves: dict[str, Any],
    out: Path,
    title: str = "",
    ceiling: dict[str, float] | None = None,
) -> Path:
    """Write the curves as a two-panel PNG (Fig. 7 (a) and (b) of seed 000).

    Parameters
    ----------
    curves : dict
        Output of :func:`learning_curves`.
    out : Path
        PNG file to write; missing parent directories are created.
    title : str, optional
        Figure title.
    ceiling : dict, optional
        Metric -> the accuracy the labels' noise allows, drawn as dotted lines ("class"
        and "all four" in panel (a), "missing" in panel (b)).

    Returns
    -------
    Path
        ``out``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = curves["sizes"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    panels = (("class", *COLOURS, "all four"), ("missing", *MISSING_BY_COLOUR))
    labels = ("(a) object and part names", "(b) a single missing part")
    for ax, names, label in zip(axes, panels, labels, strict=True):
        for name in names:
            values = curves["scores"][name]
            ax.errorbar(
                sizes,
                np.nanmean(values, axis=0),
                yerr=np.nanstd(values, axis=0),
                marker="o",
                capsize=3,
                label=name,
                color=_LINE_COLOURS[name],
                linestyle="--" if name in ("all four", *MISSING_BY_COLOUR) else "-",
            )
        for name in (
            n for n in names if ceiling is not None and n in ("class", "all four", "missing")
        ):
            assert ceiling is not None
            ax.axhline(
                ceiling[name],
                color=_LINE_COLOURS[name],
                linestyle=":",
                linewidth=1.2,
                label=f"ceiling ({name}) {ceiling[name]:.2f}",
            )
        ax.set_xscale("log")
        ax.set_xticks(sizes, [str(int(v)) for v in sizes])
        ax.minorticks_off()
        ax.set_xlabel("training demonstrations")
        ax.set_title(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    axes[0].set_ylabel("test accuracy (mean ± sd)")
    axes[0].set_ylim(0.0, 1.02)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the process exit code."""
    parser = argparse.ArgumentParser(
        prog="python -m robots.imitation.evaluate",
        description="Goal-model learning curves on SYNTHETIC demonstrations.",
    )
    parser.add_argument("--n-per-class", type=int, default=None, help="default 120")
    parser.add_argument("--sizes", type=int, nargs="+", default=None)
    parser.add_argument("--splits", type=int, default=None, help="default 10")
    parser.add_argument(
        "--generator",
        choices=GENERATORS,
        default="simple",
        help="simple: two templates per class; procedural: the simulated crowd",
    )
    parser.add_argument(
        "--specified",
        choices=("full", "partial"),
        default="full",
        help="procedural only: fully or partially specified build HITs",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"small settings unless given: {QUICK_N_PER_CLASS} per class, sizes "
        f"{' '.join(map(str, QUICK_SIZES))}, {QUICK_SPLITS} splits",
    )
    parser.add_argument("--alpha", type=float, default=1.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--out", type=Path, default=Path("var/imitation_eval.png"), help="PNG to write"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress on stderr")
    args = parser.parse_args(argv)
    if args.generator == "simple" and args.specified != "full":
        parser.error("--specified partial needs --generator procedural")
    n_per_class = args.n_per_class or (QUICK_N_PER_CLASS if args.quick else 120)
    sizes = args.sizes or list(QUICK_SIZES if args.quick else DEFAULT_SIZES)
    splits = args.splits or (QUICK_SPLITS if args.quick else 10)

    from robots.sim.crowd_demos import accuracy_ceiling

    start = time.perf_counter()
    data = generate(
        n_per_class, random_state=args.seed, generator=args.generator, specified=args.specified
    )
    grids, classes, parts = data.grids, data.classes, data.parts
    ceiling = accuracy_ceiling(classes, parts, data.oracle)
    curves = learning_curves(
        extract_features(grids),
        classes,
        parts,
        sizes,
        n_splits=splits,
        alpha=args.alpha,
        random_state=args.seed,
        progress=None if args.no_progress else ProgressLine(1, "goal-model fits"),
    )
    mode = "" if args.generator == "simple" else f", {args.specified} specification"
    title = (
        f"synthetic demonstrations ({args.generator}{mode}): {len(grids)} ({len(CLASSES)} "
        f"classes x {n_per_class}), {splits} random 80/20 splits, alpha={args.alpha:g}"
    )
    print(title)
    print(format_table(curves, ceiling))
    print(
        "ceiling: accuracy of the Bayes-optimal predictor that knows what generated each "
        "demonstration (class and canonical part names; for spam only the colours used)"
    )
    path = plot_curves(curves, args.out, title, ceiling)
    print(f"plot: {path} ({time.perf_counter() - start:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
