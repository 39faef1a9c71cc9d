"""Declared settings: a name, a type, a default, bounds, the environment variable, a line.

``crowdplatform/settings.py`` declares every application setting once with
:class:`Setting` and binds them with :func:`bind`; the system check
(``crowdplatform.core.checks``) validates the values in force (types, ranges), and
``docs/settings.md`` is the table of them (a test keeps the two in step). No Django here:
settings.py imports this before Django is configured.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Setting:
    """One application setting.

    ``env`` names the environment variable an operator sets (``None``: not read from the
    environment, only from a settings override). ``kind`` is ``int``, ``float``, ``bool``,
    ``str`` or ``list`` (comma-separated in the environment). ``minimum``/``maximum`` bound
    numbers; ``choices`` bounds strings; ``nullable`` allows ``None``.
    """

    name: str
    kind: type
    default: Any
    doc: str
    env: str | None = None
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] | None = None
    nullable: bool = False
    group: str = "general"
    default_doc: str | None = None
    validate: Callable[[Any], str | None] | None = field(default=None, compare=False)

    def parse(self, raw: str) -> Any:
        text = raw.strip()
        if self.nullable and text.lower() in {"", "none", "null"}:
            return None
        if self.kind is bool:
            if text.lower() in {"1", "true", "yes", "on"}:
                return True
            if text.lower() in {"0", "false", "no", "off"}:
                return False
            raise ValueError(f"{self.env} must be a boolean (1/0, true/false), not {raw!r}")
        if self.kind is list:
            return [item.strip() for item in text.split(",") if item.strip()]
        try:
            return self.kind(text)
        except ValueError as exc:
            raise ValueError(f"{self.env} must be {self.kind.__name__}, not {raw!r}") from exc

    def problem(self, value: Any) -> str | None:
        """Why ``value`` is not acceptable, or None."""
        if value is None:
            return None if self.nullable else f"{self.name} must not be None"
        if self.kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if self.kind is list:
            if not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
                return f"{self.name} must be a list of strings"
        elif self.kind is int and (isinstance(value, bool) or not isinstance(value, int)):
            return f"{self.name} must be an integer, not {value!r}"
        elif not isinstance(value, self.kind):
            return f"{self.name} must be {self.kind.__name__}, not {value!r}"
        if self.minimum is not None and value < self.minimum:
            return f"{self.name} must be at least {self.minimum}, not {value!r}"
        if self.maximum is not None and value > self.maximum:
            return f"{self.name} must be at most {self.maximum}, not {value!r}"
        if self.choices is not None and value not in self.choices:
            return f"{self.name} must be one of {', '.join(self.choices)}, not {value!r}"
        if self.validate is not None:
            return self.validate(value)
        return None


def bind(
    declared: Iterable[Setting], namespace: dict[str, Any], environ: Mapping[str, str] | None = None
) -> None:
    """Set each declared setting in ``namespace`` from the environment or its default."""
    environ = os.environ if environ is None else environ
    for setting in declared:
        raw = environ.get(setting.env) if setting.env else None
        value = setting.parse(raw) if raw else setting.default
        if isinstance(value, list):
            value = list(value)
        namespace[setting.name] = value


def markdown_table(declared: Iterable[Setting]) -> str:
    """The table of ``docs/settings.md`` (grouped, in declaration order)."""
    lines: list[str] = []
    group = None
    for s in declared:
        if s.group != group:
            group = s.group
            lines += ["", f"## {group}", "", "| setting | environment | type | default | meaning |"]
            lines.append("|---|---|---|---|---|")
        bounds = []
        if s.minimum is not None:
            bounds.append(f"≥ {s.minimum:g}")
        if s.maximum is not None:
            bounds.append(f"≤ {s.maximum:g}")
        if s.choices:
            bounds.append(" / ".join(s.choices))
        kind = s.kind.__name__ + (f" ({', '.join(bounds)})" if bounds else "")
        default = ",".join(s.default) if isinstance(s.default, list | tuple) else s.default
        shown = s.default_doc if s.default_doc is not None else f"`{default}`"
        env = f"`{s.env}`" if s.env else "—"
        lines.append(f"| `{s.name}` | {env} | {kind} | {shown} | {s.doc} |")
    return "\n".join(lines).lstrip("\n") + "\n"
