"""PURE of Django: what every reproduction returns and how it is printed and saved.

An experiment is a function ``run(*, seed, quick, out_dir, progress) -> Outcome``
registered under its name in :data:`robots.reproduce.EXPERIMENTS`. Its :class:`Outcome`
holds the rows of the side-by-side table (the paper's figure, ours, the difference), the
JSON-ready data behind the plot, and the PNG it wrote.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

Progress = Callable[[str], None]

#: The simulated crowds every experiment can run with: the one calibrated from the papers
#: and a harsher one (more spam, less accurate and less careful people; each module says
#: what "harsh" changes).
CROWDS = ("calibrated", "harsh")


def _silent(message: str) -> None:
    return None


Value = float | int | str | bool | None


@dataclass
class Row:
    """One figure: what the paper reports and what this run measured.

    ``paper`` and ``ours`` are numbers where the paper gives one, else short statements
    (e.g. ``"C lowest"``) and ``True``/``False`` for whether the run shows the same.
    """

    metric: str
    paper: Value
    ours: Value
    unit: str = ""
    note: str = ""

    @property
    def difference(self) -> float | None:
        if isinstance(self.paper, bool) or isinstance(self.ours, bool):
            return None
        if isinstance(self.paper, int | float) and isinstance(self.ours, int | float):
            return float(self.ours) - float(self.paper)
        return None


@dataclass
class Outcome:
    name: str
    title: str
    rows: list[Row]
    data: dict[str, Any] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    assumptions: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "title": self.title,
            "rows": [asdict(r) | {"difference": r.difference} for r in self.rows],
            "assumptions": self.assumptions,
            "data": self.data,
            "files": self.files,
        }

    def write(self, out_dir: Path) -> Path:
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / f"{self.name}.json"
        path.write_text(json.dumps(self.to_json(), indent=2, default=_plain) + "\n")
        return path


def _plain(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")


def _text(value: Value, unit: str = "") -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return f"{value}{unit}"
    if isinstance(value, float):
        if math.isnan(value):
            return "-"
        magnitude = abs(value)
        text = f"{value:.4f}" if magnitude < 0.1 and value != 0 else f"{value:.3g}"
        if magnitude >= 100:
            text = f"{value:.0f}"
        elif magnitude >= 10:
            text = f"{value:.1f}"
        return f"{text}{unit}"
    return str(value)


def format_table(outcome: Outcome) -> str:
    """The side-by-side table: metric | paper | ours | difference."""
    header = ("metric", "paper", "ours", "difference")
    body = []
    for r in outcome.rows:
        diff = r.difference
        body.append(
            (
                r.metric,
                _text(r.paper, r.unit),
                _text(r.ours, r.unit),
                "-" if diff is None else (("+" if diff >= 0 else "") + _text(diff, r.unit)),
            )
        )
    widths = [max(len(h), *(len(row[i]) for row in body)) for i, h in enumerate(header)]
    lines = [f"{outcome.name}: {outcome.title}"]
    lines.append("  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)))
    lines.append("  ".join("-" * w for w in widths))
    for row in body:
        lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)))
    return "\n".join(lines)


def mean_sd(values: Sequence[float]) -> tuple[float, float]:
    n = len(values)
    if n == 0:
        return math.nan, math.nan
    mean = math.fsum(values) / n
    if n < 2:
        return mean, 0.0
    return mean, math.sqrt(math.fsum((v - mean) ** 2 for v in values) / (n - 1))


def pyplot() -> Any:
    """matplotlib's pyplot on the Agg backend (the reproduce plots need the ``plots`` extra)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise RuntimeError(
            "the reproduction plots need matplotlib: pip install -e '.[plots]'"
        ) from exc
    return plt
