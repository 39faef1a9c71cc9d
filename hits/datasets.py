"""Datasets built from approved HIT answers, for the learning code (robots app).

- :func:`demonstrations`: every approved answer of a ``build`` campaign is one
  :class:`Demonstration` (grid, class, part name per colour, source, worker) — seed 000
  §IV-A. Nothing is averaged: each model is one training example. ``specified`` keeps
  the answers of fully (``"full"``) or partially (``"partial"``) specified campaigns only.
- :func:`satisfaction_scores`: the approved ``rate`` answers, per rated model id (normally a
  ``Demonstration.key``), averaged into the crowd-satisfaction score of seed 000 eq. 3:
  mean rating 1..5, normalised ``(mean - 1) / 4`` in [0, 1], and the number of ratings.
- :func:`demonstrations_csv` / :func:`demonstrations_json`: the export the requester admin
  offers (CSV with one column per cell code string, or JSON with the grid as a list).

Class and part names are normalised for learning (lower case, single spaces: "Roof " and
"roof" are one part); titles are kept as typed. Answers were validated by the kind on submit; a row that no longer parses (edited by
hand, an older format) is skipped and logged rather than breaking the whole dataset.
"""

from __future__ import annotations

import csv
import io
import json
import logging
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass

from django.db.models import Q

from hits.exports import spreadsheet_safe
from hits.kinds import KindValidationError
from hits.kinds.build import COLOURS, clean_grid, clean_part_names
from hits.kinds.rate import collect_ratings, satisfaction
from hits.models import Assignment

log = logging.getLogger(__name__)

BUILD, RATE = "build", "rate"
APPROVED = Assignment.Status.APPROVED


@dataclass(frozen=True)
class Demonstration:
    """One approved block model. ``grid`` is 81 cell codes, row-major, 0 empty,
    1 red, 2 yellow, 3 green, 4 blue; ``part_names`` is (red, yellow, green, blue) with
    ``""`` for an unused colour; ``title`` is the worker's title ("" when none)."""

    key: str
    grid: tuple[int, ...]
    class_name: str
    part_names: tuple[str, str, str, str]
    source: str
    worker_id: int | None
    campaign_id: int
    title: str = ""


@dataclass(frozen=True)
class Satisfaction:
    mean: float
    normalised: float
    count: int


def normalise_name(name: str) -> str:
    """The form a class or part name takes in the dataset: lower case, single spaces."""
    return " ".join(name.split()).casefold()


def demonstration_key(assignment_id: int) -> str:
    return f"assignment:{assignment_id}"


SPECIFIED = ("full", "partial")


def _approved(kind: str, campaign_ids: Sequence[int] | None):
    qs = Assignment.objects.filter(status=APPROVED, hit__campaign__kind=kind)
    if campaign_ids is not None:
        qs = qs.filter(hit__campaign_id__in=list(campaign_ids))
    return qs.order_by("id")


def _specified(qs, specified: str | None):
    """Only the answers of fully or partially specified campaigns (``None``: both).

    A build config is stored cleaned, with ``specified`` filled in; a config without it
    (written by hand) counts as fully specified, the kind's default.
    """
    if specified is None:
        return qs
    if specified not in SPECIFIED:
        raise ValueError(f"specified must be one of {SPECIFIED} or None, got {specified!r}")
    chosen = Q(hit__campaign__config__specified=specified)
    if specified == "full":
        chosen |= ~Q(hit__campaign__config__has_key="specified")
    return qs.filter(chosen)


def demonstrations(
    *, campaign_ids: list[int] | None = None, specified: str | None = None
) -> list[Demonstration]:
    """The demonstration dataset: approved build answers, oldest first.

    ``campaign_ids`` limits it to those campaigns (``None``: every build campaign);
    ``specified`` to fully (``"full"``) or partially (``"partial"``) specified campaigns
    (``None``: both).
    """
    rows = _specified(_approved(BUILD, campaign_ids), specified).values_list(
        "id",
        "answer",
        "worker_id",
        "hit__payload",
        "hit__campaign_id",
        "hit__campaign__config",
    )
    out = []
    for assignment_id, answer, worker_id, payload, campaign_id, config in rows.iterator():
        demo = demonstration_from(
            assignment_id=assignment_id,
            answer=answer,
            payload=payload,
            config=config,
            worker_id=worker_id,
            campaign_id=campaign_id,
        )
        if demo is not None:
            out.append(demo)
    return out


def demonstration_from(
    *,
    assignment_id: int,
    answer: object,
    payload: object,
    config: object,
    worker_id: int | None,
    campaign_id: int,
) -> Demonstration | None:
    """One approved build answer as a :class:`Demonstration` (``None`` if it is unusable)."""
    try:
        if not isinstance(answer, dict) or not isinstance(payload, dict):
            raise KindValidationError({"answer": "not an object"})
        grid = clean_grid(answer.get("cells"), limit=None)
        names = answer.get("part_names") or payload.get("part_names") or [""] * len(COLOURS)
        names = clean_part_names(names)
    except KindValidationError as exc:
        log.warning("assignment %s: skipped in demonstrations (%s)", assignment_id, exc)
        return None
    used = [any(c == code for c in grid) for code in range(1, len(COLOURS) + 1)]
    source = (config or {}).get("data_source", "crowd") if isinstance(config, dict) else "crowd"
    title = answer.get("title")
    return Demonstration(
        key=demonstration_key(assignment_id),
        grid=tuple(grid),
        class_name=normalise_name(str(payload.get("class_name", ""))),
        part_names=tuple(  # type: ignore[arg-type]
            normalise_name(n) if u else "" for n, u in zip(names, used, strict=True)
        ),
        source=source if source in ("local", "crowd") else "crowd",
        worker_id=worker_id,
        campaign_id=campaign_id,
        title=title if isinstance(title, str) else "",
    )


def satisfaction_scores(*, campaign_ids: list[int] | None = None) -> dict[str, Satisfaction]:
    """Crowd satisfaction per rated model id over approved rate answers.

    A model rated in several HITs or campaigns pools all its ratings.
    """
    answers = (a for a in _approved(RATE, campaign_ids).values_list("answer", flat=True).iterator())
    per_model = collect_ratings(a for a in answers if isinstance(a, dict))
    return {model_id: Satisfaction(**satisfaction(v)) for model_id, v in per_model.items()}  # type: ignore[arg-type]


# --------------------------------------------------------------------------- exports

CSV_COLUMNS = (
    "key",
    "class_name",
    "title",
    "part_red",
    "part_yellow",
    "part_green",
    "part_blue",
    "source",
    "worker_id",
    "campaign_id",
    "grid",
)


def demonstrations_csv(demos: Iterable[Demonstration]) -> str:
    """CSV, one row per demonstration; ``grid`` is 81 digits row by row (``0`` empty,
    ``1`` red, ``2`` yellow, ``3`` green, ``4`` blue)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for d in demos:
        writer.writerow(
            [
                d.key,
                spreadsheet_safe(d.class_name),
                spreadsheet_safe(d.title),
                *(spreadsheet_safe(n) for n in d.part_names),
                d.source,
                "" if d.worker_id is None else d.worker_id,
                d.campaign_id,
                "".join(str(c) for c in d.grid),
            ]
        )
    return buf.getvalue()


def demonstrations_json(demos: Iterable[Demonstration]) -> str:
    """A JSON list of objects with the :class:`Demonstration` fields (grid as 81 ints)."""
    rows = []
    for d in demos:
        row = asdict(d)
        row["grid"] = list(d.grid)
        row["part_names"] = list(d.part_names)
        rows.append(row)
    return json.dumps(rows, ensure_ascii=False, indent=1)
