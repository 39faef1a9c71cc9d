"""PURE of Django: the papers' experiments, reproduced side by side with their numbers.

``python manage.py reproduce NAME [--seed S] [--quick]`` (or ``python -m robots.reproduce``)
runs one of :data:`EXPERIMENTS`, prints the paper's figure, ours and the difference, and
writes ``var/reproduce/NAME.json`` and ``NAME.png``. ``docs/reproduction.md`` collects the
results and says why they differ.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from robots.reproduce import seed000, seed001, seed002
from robots.reproduce.base import CROWDS, Outcome, Progress

__all__ = ["CROWDS", "DEFAULT_OUT", "EXPERIMENTS", "ON_PLATFORM", "run"]

Experiment = Callable[..., Outcome]

#: name -> run(*, seed, quick, out_dir, progress) -> Outcome
EXPERIMENTS: dict[str, Experiment] = {
    "seed000-fig5": seed000.fig5,
    "seed000-fig7": seed000.fig7,
    "seed000-fig8": seed000.fig8,
    "seed001-glove": seed001.glove,
    "seed001-bottles": seed001.bottles,
    "seed001-cm": seed001.matching_constant,
    "seed002-table1": seed002.table1,
}

DEFAULT_OUT = Path("var/reproduce")
#: Experiments whose people can answer through the platform's HIT pages (``--platform``).
ON_PLATFORM = ("seed000-fig8",)


def run(
    name: str,
    *,
    seed: int = 0,
    quick: bool = False,
    out_dir: Path = DEFAULT_OUT,
    progress: Progress | None = None,
    crowd: str = "calibrated",
    collect: Any = None,
) -> Outcome:
    """Run experiment ``name`` with the ``crowd`` of :data:`CROWDS`; writes its JSON and PNG
    into ``out_dir`` (``NAME.json``; ``NAME-harsh.json`` for the harsher crowd)."""
    if name not in EXPERIMENTS:
        known = ", ".join(EXPERIMENTS)
        raise KeyError(f"unknown experiment {name!r}; choose one of: {known}")
    if crowd not in CROWDS:
        raise KeyError(f"unknown crowd {crowd!r}; choose one of: {', '.join(CROWDS)}")
    if collect is not None and name not in ON_PLATFORM:
        raise KeyError(f"only {', '.join(ON_PLATFORM)} can be answered on the platform")
    out_dir = out_dir if crowd == "calibrated" else out_dir / crowd
    out_dir.mkdir(parents=True, exist_ok=True)
    outcome = EXPERIMENTS[name](
        seed=seed,
        quick=quick,
        out_dir=out_dir,
        progress=progress or (lambda message: None),
        crowd=crowd,
        **({"collect": collect} if collect is not None else {}),
    )
    if crowd != "calibrated":
        outcome.title += f" -- {crowd} crowd"
    json_path = outcome.write(out_dir)
    outcome.files.insert(0, str(json_path))
    return outcome
