"""Synthetic labelled demonstrations that stand in for crowd data (seed 000, section V-B).

Nothing here comes from real workers: :func:`make_demonstrations` draws *synthetic* 9 x 9
block models of the paper's nine classes from hand-drawn templates, imitating what a crowd
does to them. Each demonstration is built by one of a pool of synthetic workers, and each
worker has a style:

* which of the two templates of a class they favour, and whether they mirror it;
* where on the board they build (the model is translated anywhere it fits);
* how sloppy they are: blocks dropped from, or added next to, a part (jitter);
* how often they use a synonym for a part name ("wheels" for "wheel") or leave out an
  optional part (the colour is then empty and its part name ``""``).

A few workers are spammers: their grids are random blocks with random labels. Every grid
has at least one block, and at most 15 blocks of each colour (the paper's supply).

This is the *simple* generator: two templates per class make most models of a class
translated copies of each other, its synonym noise is applied to fully specified labels
and its spam gets random classes, where the platform's spam keeps the HIT's class. The
*procedural* generator, :func:`robots.sim.crowd_demos.crowd_demonstrations`, stands in for
people far better (rule-drawn shapes, worker habits, free text only in partially
specified HITs, spam that keeps the HIT's class, multi-account duplicate spam); choose it
with ``generator="procedural"`` in :func:`make_demonstrations` or :func:`generate`. The
simple one stays the default so that existing figures and fixtures do not move.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from robots.imitation._grids import MAX_BLOCKS_PER_COLOUR, N_COLOURS, SIDE, IntArray
from robots.imitation.goal_model import StrArray
from robots.imitation.vocabulary import CLASSES, OPTIONAL, PARTS, SYNONYMS

__all__ = [
    "CLASSES",
    "GENERATORS",
    "OPTIONAL",
    "PARTS",
    "Generated",
    "generate",
    "make_demonstrations",
]

#: Generators :func:`generate` and :func:`make_demonstrations` know.
GENERATORS = ("simple", "procedural")

_T = {
    "car": (
        ["..YYY..", ".RRRRR.", "RRRRRRR", ".BB.BB."],
        ["..RRRR..", ".RYYYYR.", "RRRRRRRR", "..B..B.."],
    ),
    "person": (
        ["..Y..", ".YYY.", "BRRRB", "B.R.B", "..R..", ".G.G.", ".G.G."],
        [".YYY.", ".YYY.", "BRRRB", ".RRR.", ".G.G.", ".G.G.", "GG.GG"],
    ),
    "house": (
        ["...R...", "..RRR..", ".RRRRR.", ".BYBYB.", ".BBGBB.", ".BBGBB."],
        [".RRRR.", "RRRRRR", "BBBBBB", "BYYBGB", "BBBBGB"],
    ),
    "flower": (
        [".R.", "RYR", ".R.", ".G.", ".G.", ".G."],
        [".RRR.", "RYYYR", "RYYYR", ".RRR.", "..G..", "G.G.G", ".GGG.", "..G.."],
    ),
    "fish": (
        ["...G....", ".RRRR..B", "RYRRRRBB", ".RRRR..B", "...G...."],
        ["..GG..", ".RRRRB", "RYRRRB", ".RRRRB", "...G.."],
    ),
    "snake": (
        ["GG....", ".G....", ".GGG..", "...G..", "...GYR"],
        [".GG.GGYR", "G..G...."],
    ),
    "turtle": (
        [".B...B.", "..GGG..", ".GGGGGY", "..GGG..", ".B...B."],
        [".B..B..", ".GGGG..", "GGGGGYY", ".GGGG..", ".B..B.."],
    ),
    "chick": (
        ["..YY.", ".YYYR", ".YY..", "YYYY.", ".YYY.", ".B.B."],
        [".YY..", "YYYRR", ".YY..", "YYYYY", ".YYY.", "..B..", ".BB.."],
    ),
    "tree": (
        ["..GGG..", ".GRGRG.", ".GGGGG.", "..GRG..", "...Y...", "...Y...", "..YYY.."],
        ["...G...", "..GGG..", ".GRGGG.", "GGGGGRG", "...Y...", "...Y..."],
    ),
}
_CODES = {".": 0, "R": 1, "Y": 2, "G": 3, "B": 4}


def _template(rows: list[str]) -> IntArray:
    width = max(len(r) for r in rows)
    out = np.array([[_CODES[ch] for ch in r.ljust(width, ".")] for r in rows], dtype=np.int64)
    return out


TEMPLATES: dict[str, tuple[IntArray, IntArray]] = {
    name: (_template(a), _template(b)) for name, (a, b) in _T.items()
}


def _jitter(grid: IntArray, colour: int, rng: np.random.Generator) -> None:
    """Drop one block of ``colour`` or add one next to it (in place, within limits)."""
    mine = grid == colour
    count = int(mine.sum())
    if count > 1 and (count >= MAX_BLOCKS_PER_COLOUR or rng.random() < 0.5):
        cells = np.flatnonzero(mine)
        grid.flat[rng.choice(cells)] = 0
        return
    if count >= MAX_BLOCKS_PER_COLOUR:
        return
    near = np.zeros_like(mine)
    near[1:, :] |= mine[:-1, :]
    near[:-1, :] |= mine[1:, :]
    near[:, 1:] |= mine[:, :-1]
    near[:, :-1] |= mine[:, 1:]
    free = np.flatnonzero(near & (grid == 0))
    if free.size:
        grid.flat[rng.choice(free)] = colour


def _honest(
    name: str, worker: dict[str, float], rng: np.random.Generator
) -> tuple[IntArray, list[str], list[str]]:
    template = TEMPLATES[name][0 if rng.random() < worker["variant"] else 1]
    if rng.random() < worker["mirror"]:
        template = template[:, ::-1]
    labels = list(PARTS[name])
    shape = template.copy()
    for k in OPTIONAL[name]:
        if rng.random() < worker["omit"]:
            shape[shape == k + 1] = 0
            labels[k] = ""
    h, w = shape.shape
    grid = np.zeros((SIDE, SIDE), dtype=np.int64)
    top, left = rng.integers(0, SIDE - h + 1), rng.integers(0, SIDE - w + 1)
    grid[top : top + h, left : left + w] = shape
    for _ in range(rng.poisson(worker["jitter"])):
        used = [k + 1 for k in range(N_COLOURS) if labels[k]]
        _jitter(grid, int(rng.choice(used)), rng)
    truth = list(labels)
    for k, label in enumerate(labels):
        if label in SYNONYMS and rng.random() < worker["synonym"]:
            labels[k] = str(rng.choice(SYNONYMS[label]))
    return grid.ravel(), labels, truth


def _spam(rng: np.random.Generator) -> tuple[IntArray, str, list[str]]:
    n_blocks = int(rng.integers(1, 31))
    colours = rng.integers(1, N_COLOURS + 1, n_blocks)
    keep = np.zeros(n_blocks, dtype=bool)
    for k in range(1, N_COLOURS + 1):
        keep[np.flatnonzero(colours == k)[:MAX_BLOCKS_PER_COLOUR]] = True
    grid = np.zeros(SIDE * SIDE, dtype=np.int64)
    grid[rng.choice(SIDE * SIDE, n_blocks, replace=False)[keep]] = colours[keep]
    vocab = [sorted({PARTS[c][k] for c in CLASSES}) for k in range(N_COLOURS)]
    return grid, str(rng.choice(CLASSES)), [str(rng.choice(v)) for v in vocab]


class Generated(NamedTuple):
    """Labelled demonstrations and what generated each (for the accuracy ceiling)."""

    grids: IntArray
    """(N, 81) cell codes."""
    classes: StrArray
    """(N,) recorded class names."""
    parts: StrArray
    """(N, 4) recorded part names, ``""`` for an unused colour."""
    oracle: StrArray
    """(N,) what generated each grid: ``class|red|yellow|green|blue`` (the canonical
    names drawn) for honest work, ``<spam>|`` and the colours used for spam; see
    :func:`robots.sim.crowd_demos.accuracy_ceiling`."""


def generate(
    n_per_class: int = 100,
    random_state: int | np.random.Generator | None = None,
    *,
    generator: str = "simple",
    specified: str = "full",
    n_workers: int | None = None,
    spam_rate: float | None = None,
) -> Generated:
    """Synthetic demonstrations of the nine classes with their generating labels.

    Parameters
    ----------
    n_per_class : int, default=100
        Build requests per class (the paper posted 100 per class).
    random_state : int, numpy Generator or None
        Seed; the same seed gives the same demonstrations.
    generator : {"simple", "procedural"}, default="simple"
        ``"simple"``: this module's two templates per class; ``"procedural"``:
        :func:`robots.sim.crowd_demos.crowd_demonstrations` (in HIT order, not shuffled).
    specified : {"full", "partial"}, default="full"
        Procedural only: fully or partially specified build HITs.
    n_workers : int, optional
        Worker pool (default 20 for simple, ``CrowdConfig().n_workers`` for procedural).
    spam_rate : float, optional
        Simple: share of spamming workers (default 0.05); procedural: share of HITs
        answered by spam (default ``CrowdConfig().spam_share``).

    Returns
    -------
    Generated
    """
    if generator not in GENERATORS:
        raise ValueError(f"generator must be one of {', '.join(GENERATORS)}")
    if generator == "procedural":
        from dataclasses import replace

        from robots.sim.crowd_demos import CrowdConfig, crowd_demonstrations

        config = CrowdConfig()
        if n_workers is not None:
            config = replace(config, n_workers=n_workers)
        if spam_rate is not None:
            config = replace(config, spam_share=spam_rate)
        demos = crowd_demonstrations(
            n_per_class, specified=specified, config=config, random_state=random_state
        )
        return Generated(demos.grids, demos.classes, demos.parts, demos.oracle_keys())
    if specified != "full":
        raise ValueError("the simple generator has fully specified labels only")
    return _simple(
        n_per_class,
        random_state,
        n_workers=20 if n_workers is None else n_workers,
        spam_rate=0.05 if spam_rate is None else spam_rate,
    )


def make_demonstrations(
    n_per_class: int = 100,
    random_state: int | np.random.Generator | None = None,
    *,
    n_workers: int | None = None,
    spam_rate: float | None = None,
    generator: str = "simple",
    specified: str = "full",
) -> tuple[IntArray, StrArray, StrArray]:
    """Draw synthetic labelled demonstrations of the nine classes.

    ``generate(...)`` without the generating labels; see :func:`generate` for
    ``generator`` and ``specified``.

    Parameters
    ----------
    n_per_class : int, default=100
        Build requests per class (the paper posted 100 per class).
    random_state : int, numpy Generator or None
        Seed; the same seed gives the same demonstrations.
    n_workers : int, optional
        Size of the synthetic worker pool (simple: default 20; each request goes to a
        random worker).
    spam_rate : float, optional
        Simple: fraction of the workers (rounded, default 0.05) who are spammers: random
        grids, random labels. Procedural: share of HITs answered by spam.

    Returns
    -------
    grids : ndarray of int64, shape (9 * n_per_class, 81)
        Row-major 9 x 9 grids, 0 empty, 1 red, 2 yellow, 3 green, 4 blue; shuffled.
    classes : ndarray of str, shape (9 * n_per_class,)
        Class names (from :data:`CLASSES`).
    parts : ndarray of str, shape (9 * n_per_class, 4)
        Part names per colour; ``""`` for an unused colour.
    """
    out = generate(
        n_per_class,
        random_state,
        generator=generator,
        specified=specified,
        n_workers=n_workers,
        spam_rate=spam_rate,
    )
    return out.grids, out.classes, out.parts


def _simple(
    n_per_class: int,
    random_state: int | np.random.Generator | None,
    *,
    n_workers: int,
    spam_rate: float,
) -> Generated:
    if n_per_class < 1 or n_workers < 1 or not 0.0 <= spam_rate <= 1.0:
        raise ValueError("need n_per_class >= 1, n_workers >= 1 and 0 <= spam_rate <= 1")
    rng = np.random.default_rng(random_state)
    n_spammers = round(spam_rate * n_workers)
    workers = [
        {
            "spammer": float(i < n_spammers),
            "variant": float(rng.beta(2.0, 2.0)),
            "mirror": float(rng.choice([0.0, 0.5, 1.0])),
            "jitter": float(rng.uniform(0.0, 2.5)),
            "synonym": float(rng.choice([0.0, 0.0, 0.3])),
            "omit": float(rng.choice([0.0, 0.1, 0.3])),
        }
        for i in range(n_workers)
    ]
    grids, classes, parts, oracle = [], [], [], []
    for name in CLASSES:
        for w in rng.integers(0, n_workers, n_per_class):
            if workers[w]["spammer"]:
                grid, label, labels = _spam(rng)
                used = "".join("1" if (grid == k).any() else "0" for k in range(1, N_COLOURS + 1))
                key = "<spam>|" + used
            else:
                grid, labels, truth = _honest(name, workers[w], rng)
                label = name
                key = "|".join([name, *truth])
            grids.append(grid)
            classes.append(label)
            parts.append(labels)
            oracle.append(key)
    order = rng.permutation(len(grids))
    return Generated(
        np.stack(grids)[order],
        np.array(classes, dtype=str)[order],
        np.array(parts, dtype=str)[order],
        np.array(oracle, dtype=str)[order],
    )
