"""PURE of Django: what every scenario gets (:class:`ScenarioContext`) and how they are found.

A scenario module ``robots/scenarios/<name>.py`` defines::

    NAME = "bottles"                      # the name run_scenario takes (may contain "-")
    DESCRIPTION = "one line for --help"
    def run(ctx: ScenarioContext) -> dict: ...

``run`` drives the robot and the simulated people against ``ctx.base_url`` (HTTP only),
reports progress through ``ctx.progress``, writes its PNG plots and rendered frames into
``ctx.out_dir`` and returns a JSON-ready report (the command writes it as ``report.json``).
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any


def _silent(message: str, fraction: float | None = None) -> None:
    return None


@dataclass
class ScenarioContext:
    """Where the platform is and who the scenario acts as."""

    base_url: str  # e.g. "http://127.0.0.1:8123" (no trailing slash)
    robot_token: str  # API token of the scenario's robot client
    out_dir: Path  # var/scenarios/<name>/, created by the command
    seed: int = 0
    players: int = 8  # simulated game players
    workers: int = 6  # simulated HIT workers
    quick: bool = False  # small sizes (tests, a first try)
    # progress(message, fraction in [0, 1] or None)
    progress: Callable[[str, float | None], None] = _silent
    # The person acting for the robot (imitation scenario), a requester, etc.:
    # {"user": {"username", "password"}, "requester": {...}, "attribute_groups": {...}}
    accounts: dict[str, Any] = field(default_factory=dict)


def registry() -> dict[str, ModuleType]:
    """Every scenario module under ``robots.scenarios``, by its ``NAME``."""
    import robots.scenarios as package

    found: dict[str, ModuleType] = {}
    for info in pkgutil.iter_modules(package.__path__):
        if info.name.startswith("_") or info.name == "base":
            continue
        module = importlib.import_module(f"robots.scenarios.{info.name}")
        name = getattr(module, "NAME", None)
        if isinstance(name, str) and callable(getattr(module, "run", None)):
            found[name] = module
    return dict(sorted(found.items()))
