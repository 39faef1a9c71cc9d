"""The ``build`` HIT kind: build a 2D block model on the robot's 9 x 9 tabletop grid.

Seed 000 §III-C / §IV-A: the worker clicks cells of a 9 x 9 grid (the robot's 41.4 cm
tabletop, 4.6 cm cells) to place red, yellow, green and blue blocks, at most 15 of each.
A grey header says what to build. The campaign chooses

- ``specified``: ``"full"`` (the HIT gives the class name and a part name per colour, shown
  next to each colour) or ``"partial"`` (the HIT gives the class; the worker types the
  part names of the colours they used, and a title for the model);
- ``data_source``: ``"local"`` (local demonstrators) or ``"crowd"`` (online workers), a
  label carried into the demonstration dataset;
- ``instruction_variant``: one of :data:`INSTRUCTION_VARIANTS`.

Payload ``{"class_name": str, "part_names": [red, yellow, green, blue]}`` (``part_names``
only when fully specified; ``""`` for a colour the model does not use).
Answer ``{"cells": [81 ints 0..4], "title": str, "part_names": [4 str]}``, row-major,
0 empty, 1 red, 2 yellow, 3 green, 4 blue. The title is required when partially
specified and optional (may be ``""``) when fully specified.

Every check is a pure function of plain data (no database), so it is unit-tested alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from django.utils.html import escape, format_html, format_html_join
from django.utils.safestring import SafeString, mark_safe

from crowdplatform.core.grid import COLOUR_HEX, COLOURS, MAX_PER_COLOUR, N_CELLS, SIDE
from crowdplatform.core.text import text_problem
from hits.kinds import KindValidationError, register

#: Side of the square grid; the tabletop is 41.4 cm, a cell (one block) 4.6 cm.
MAX_NAME = 40
MAX_TITLE = 80
MAX_CLASS_NAME = 60

DATA_SOURCES = ("local", "crowd")
SPECIFIED = ("full", "partial")
#: Instruction variants a campaign chooses between (``config["instruction_variant"]``); the
#: texts live in templates/hits/kinds/build.html: "concise" is one line, "detailed" explains
#: why and how (one colour per part, the click cycle, 15 blocks per colour).
INSTRUCTION_VARIANTS = ("concise", "detailed")
DEFAULT_CONFIG = {"data_source": "crowd", "instruction_variant": "concise", "specified": "full"}


# --------------------------------------------------------------------------- pure helpers


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def clean_grid(
    value: Any, *, field: str = "cells", limit: int | None = MAX_PER_COLOUR
) -> list[int]:
    """Return ``value`` as a list of 81 cell codes 0..4 or raise naming ``field``.

    With ``limit`` set, at most that many blocks of each colour are allowed. At least one
    block is always required (a blank grid is blank work).
    """
    if not isinstance(value, list | tuple):
        raise KindValidationError({field: f"must be a list of {N_CELLS} cell codes 0..4"})
    if len(value) != N_CELLS:
        raise KindValidationError(
            {field: f"must have {N_CELLS} cells (9 x 9, row by row), got {len(value)}"}
        )
    for i, cell in enumerate(value):
        if not _is_int(cell) or not 0 <= cell <= len(COLOURS):
            raise KindValidationError(
                {
                    field: f"cell {i} must be an integer 0..4 (0 empty, 1 red, 2 yellow, 3 green, 4 blue)"
                }
            )
    cells = [int(c) for c in value]
    counts = colour_counts(cells)
    if limit is not None:
        for colour, n in zip(COLOURS, counts, strict=True):
            if n > limit:
                raise KindValidationError({field: f"at most {limit} {colour} blocks (got {n})"})
    if sum(counts) == 0:
        raise KindValidationError({field: "place at least one block (the grid is empty)"})
    return cells


def colour_counts(cells: Sequence[int]) -> tuple[int, int, int, int]:
    """Blocks per colour (red, yellow, green, blue)."""
    counts = [0, 0, 0, 0]
    for cell in cells:
        if cell:
            counts[cell - 1] += 1
    return counts[0], counts[1], counts[2], counts[3]


def colours_used(cells: Sequence[int]) -> tuple[bool, bool, bool, bool]:
    c = colour_counts(cells)
    return c[0] > 0, c[1] > 0, c[2] > 0, c[3] > 0


def clean_text(value: Any, *, field: str, max_length: int, required: bool, what: str) -> str:
    """A stripped one-line string of at most ``max_length`` characters, with no character
    the database refuses (NUL, a lone surrogate)."""
    if value is None:
        value = ""
    if not isinstance(value, str):
        raise KindValidationError({field: "must be a string"})
    problem = text_problem(value)
    if problem is not None:
        raise KindValidationError({field: problem})
    text = " ".join(value.split())
    if required and not text:
        raise KindValidationError({field: f"{what} is required"})
    if len(text) > max_length:
        raise KindValidationError({field: f"at most {max_length} characters"})
    return text


def clean_part_names(value: Any, *, field: str = "part_names") -> list[str]:
    """Four strings (red, yellow, green, blue), each stripped; ``""`` for an unused colour."""
    if not isinstance(value, list | tuple) or len(value) != len(COLOURS):
        raise KindValidationError(
            {field: 'must be a list of 4 names (red, yellow, green, blue; "" where unused)'}
        )
    return [
        clean_text(v, field=f"{field}[{i}]", max_length=MAX_NAME, required=False, what="name")
        for i, v in enumerate(value)
    ]


def reject_unknown(data: dict[str, Any], allowed: Sequence[str]) -> None:
    """Refuse the first (in sorted order) key of ``data`` not in ``allowed``."""
    extra = sorted(set(data) - set(allowed))
    if extra:
        raise KindValidationError({extra[0]: f"unknown field (allowed: {', '.join(allowed)})"})


def clean_config(config: Any) -> dict[str, Any]:
    """The campaign inputs, defaults filled in (see :data:`DEFAULT_CONFIG`)."""
    if config is None:
        config = {}
    if not isinstance(config, dict):
        raise KindValidationError({"config": "must be an object"})
    reject_unknown(config, tuple(DEFAULT_CONFIG))
    out = {**DEFAULT_CONFIG, **config}
    if out["data_source"] not in DATA_SOURCES:
        raise KindValidationError({"data_source": f"must be one of {', '.join(DATA_SOURCES)}"})
    if out["instruction_variant"] not in INSTRUCTION_VARIANTS:
        raise KindValidationError(
            {"instruction_variant": f"must be one of {', '.join(INSTRUCTION_VARIANTS)}"}
        )
    if out["specified"] not in SPECIFIED:
        raise KindValidationError({"specified": f"must be one of {', '.join(SPECIFIED)}"})
    return out


def clean_payload(payload: Any, config: dict[str, Any]) -> dict[str, Any]:
    """One HIT: what to build. Fully specified HITs give at least one part name."""
    if not isinstance(payload, dict):
        raise KindValidationError({"payload": "must be an object with class_name"})
    reject_unknown(payload, ("class_name", "part_names"))
    class_name = clean_text(
        payload.get("class_name"),
        field="class_name",
        max_length=MAX_CLASS_NAME,
        required=True,
        what="the class name (what to build)",
    )
    if config.get("specified", "full") == "full":
        if payload.get("part_names") is None:
            raise KindValidationError(
                {"part_names": "a fully specified HIT gives the part name of each colour"}
            )
        names = clean_part_names(payload["part_names"])
        if not any(names):
            raise KindValidationError({"part_names": "give at least one part name"})
        return {"class_name": class_name, "part_names": names}
    if payload.get("part_names") not in (None, []):
        raise KindValidationError(
            {"part_names": "partially specified HITs let the worker name the parts; leave it out"}
        )
    return {"class_name": class_name}


def clean_answer(answer: Any, payload: dict[str, Any], config: dict[str, Any]) -> dict[str, Any]:
    """A worker's model. Returns ``{"cells", "title", "part_names"}``.

    ``part_names`` in the cleaned answer has the name of every colour used and ``""`` for
    unused colours: the HIT's names when fully specified, the worker's when partial.
    """
    if not isinstance(answer, dict):
        raise KindValidationError({"answer": "must be an object with cells, title, part_names"})
    reject_unknown(answer, ("cells", "title", "part_names"))
    if "cells" not in answer:
        raise KindValidationError({"cells": "this field is required"})
    cells = clean_grid(answer["cells"])
    used = colours_used(cells)
    partial = config.get("specified", "full") == "partial"
    title = clean_text(
        answer.get("title"),
        field="title",
        max_length=MAX_TITLE,
        required=partial,
        what="a title for your model",
    )
    if partial:
        given = answer.get("part_names")
        if given is None:
            given = ["", "", "", ""]
        names = clean_part_names(given)
        for i, colour in enumerate(COLOURS):
            if used[i] and not names[i]:
                raise KindValidationError(
                    {f"part_names[{i}]": f"name the {colour} part (you used {colour} blocks)"}
                )
    else:
        names = list(payload.get("part_names") or ["", "", "", ""])
        for i, colour in enumerate(COLOURS):
            if used[i] and not names[i]:
                raise KindValidationError(
                    {"cells": f"{colour} is not a part of this model: remove the {colour} blocks"}
                )
    return {
        "cells": cells,
        "title": title,
        "part_names": [n if u else "" for n, u in zip(names, used, strict=True)],
    }


def aggregate_models(answers: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Approved models are demonstrations as they are (nothing is averaged).

    Returns the count, a content key per model (``grid:<81 digits>``; equal keys mean
    identical models) and the models themselves.
    """
    models = [
        {
            "cells": list(a["cells"]),
            "title": a.get("title", ""),
            "part_names": list(a.get("part_names") or ["", "", "", ""]),
        }
        for a in answers
    ]
    keys = [grid_key(m["cells"]) for m in models]
    return {"count": len(models), "distinct": len(set(keys)), "keys": keys, "models": models}


def grid_key(cells: Sequence[int]) -> str:
    return "grid:" + "".join(str(int(c)) for c in cells)


def grids_equal_up_to_translation(a: Sequence[int], b: Sequence[int]) -> bool:
    """Whether ``b`` is ``a`` shifted on the grid (the same model built elsewhere)."""

    def normalise(cells: Sequence[int]) -> frozenset[tuple[int, int, int]]:
        blocks = [(i // SIDE, i % SIDE, int(c)) for i, c in enumerate(cells) if c]
        if not blocks:
            return frozenset()
        r0 = min(r for r, _, _ in blocks)
        c0 = min(c for _, c, _ in blocks)
        return frozenset((r - r0, c - c0, v) for r, c, v in blocks)

    return normalise(a) == normalise(b)


# --------------------------------------------------------------------------- rendering


def grid_html(cells: Sequence[int], *, cell_px: int = 18, label: str = "") -> SafeString:
    """A 9 x 9 table of coloured cells with inline styles (works in the admin unstyled)."""
    names = ("empty", *COLOURS)
    rows = []
    for r in range(SIDE):
        tds = format_html_join(
            "",
            '<td title="{}" style="width:{}px;height:{}px;padding:0;border:1px solid #d5d9e3;'
            'background:{}"></td>',
            (
                (
                    names[cells[r * SIDE + c]],
                    cell_px,
                    cell_px,
                    COLOUR_HEX.get(cells[r * SIDE + c], "#fff"),
                )
                for c in range(SIDE)
            ),
        )
        rows.append(format_html("<tr>{}</tr>", tds))
    return format_html(
        '<table class="hit-grid" role="img" aria-label="{}" '
        'style="border-collapse:collapse;display:inline-table;width:auto;margin:2px">{}</table>',
        label or describe_grid(cells),
        mark_safe("".join(rows)),  # noqa: S308 - every row is built by format_html
    )


def describe_grid(cells: Sequence[int]) -> str:
    counts = colour_counts(cells)
    parts = [f"{n} {c}" for c, n in zip(COLOURS, counts, strict=True) if n]
    return "block model: " + (", ".join(parts) if parts else "empty")


def render_model(answer: dict[str, Any], payload: dict[str, Any]) -> str:
    cells = answer.get("cells") or [0] * N_CELLS
    counts = colour_counts(cells)
    names = answer.get("part_names") or payload.get("part_names") or ["", "", "", ""]
    legend = format_html_join(
        "",
        '<li><span style="display:inline-block;width:.9em;height:.9em;background:{};'
        'vertical-align:middle;margin-right:.3em"></span>{}: {} ({} blocks)</li>',
        (
            (COLOUR_HEX[i + 1], colour, names[i] or "—", counts[i])
            for i, colour in enumerate(COLOURS)
            if counts[i]
        ),
    )
    return format_html(
        '<div class="hit-answer hit-answer-build"><p><strong>{}</strong>{}</p>{}'
        '<ul style="list-style:none;padding:0;margin:.4em 0">{}</ul></div>',
        payload.get("class_name", ""),
        format_html(" — “{}”", answer["title"]) if answer.get("title") else "",
        grid_html(cells),
        legend,
    )


# --------------------------------------------------------------------------- the kind


class BuildKind:
    name = "build"
    #: The settings the admin renders as form fields (type and default from the config).
    config_schema: dict[str, dict[str, Any]] = {
        "data_source": {
            "help": "local: local demonstrators; crowd: online workers (kept with the data).",
            "choices": DATA_SOURCES,
        },
        "instruction_variant": {
            "help": "Which instructions the page shows.",
            "choices": INSTRUCTION_VARIANTS,
        },
        "specified": {
            "help": "full: the HIT names the parts; partial: the worker names them.",
            "choices": SPECIFIED,
        },
    }
    label = "Build a block model (9 × 9 grid)"
    template = "hits/kinds/build.html"

    def validate_config(self, config: dict[str, Any]) -> dict[str, Any]:
        return clean_config(config)

    def validate_payload(self, payload: Any, config: dict[str, Any]) -> dict[str, Any]:
        return clean_payload(payload, clean_config(config))

    def validate_answer(
        self, answer: Any, payload: dict[str, Any], config: dict[str, Any]
    ) -> dict[str, Any]:
        return clean_answer(answer, payload, clean_config(config))

    def render_answer(self, answer: dict[str, Any], payload: dict[str, Any]) -> str:
        if not isinstance(answer, dict):
            return escape("(no answer)")
        return render_model(answer, payload)

    def aggregate(
        self,
        payload: dict[str, Any],
        answers: list[dict[str, Any]],
        config: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        return aggregate_models(answers)

    #: Answers are free-form (a whole grid): identical grids from different accounts are
    #: a copy signal on the review screen (:func:`hits.selectors.duplicate_answers`).
    free_form_answers = True

    def gold_match(
        self,
        answer: dict[str, Any],
        gold_answer: dict[str, Any],
        config: dict[str, Any] | None = None,
    ) -> bool:
        """A gold build HIT is passed by the same model anywhere on the grid."""
        return grids_equal_up_to_translation(answer.get("cells", []), gold_answer.get("cells", []))


KIND = register(BuildKind())
