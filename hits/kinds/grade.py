"""The ``grade`` HIT kind: grade a set of 4 to 10 items side by side, 1 (bad) to 10 (perfect).

Seed 002 §II-C, §III-F: candidate models (rendered as turntable videos) are shuffled into
sets of 4; the worker gives each a grade from 1 (bad) to 10 (perfect) and is told that the
better-looking one must score higher. Every item is shown 3 times, never twice in a set
(:func:`crowdplatform.quality.grading.design_grade_sets`; campaigns are made by
:mod:`hits.services.grading`). Grading is also how other workers' submissions are
checked, each drawn by its own kind (a build answer as its 9 x 9 grid).

Config ``{"unusable_below": 6, "source_campaign": null}``: a group whose best mean grade is
below ``unusable_below`` is unusable (seed 002: "best model scored below 6");
``source_campaign`` is the id of the campaign whose submissions are graded (set by
:func:`hits.services.grading.submissions_grading_create`).
Payload ``{"items": [item, ...]}``: :data:`MIN_ITEMS` to :data:`MAX_ITEMS` items with
distinct ids, each ``{"id": str, "kind": ..., ...}``: an ``"image"`` or ``"animation"``
(animated WebP, PNG) from the images app by ``image_id`` (its ``url`` becomes the stored
image's) or by ``url``; a ``"video"`` by ``url``; a ``"grid"`` by ``grid`` (81 cell codes,
drawn like the rate page draws models). A ``url`` is a path on this site (see
:func:`hits.kinds.group.clean_url`); images named by id are checked like the group kind's
crops (exist; the campaign owner's, :meth:`GradeKind.validate_payload_for_owner`). An item
may carry ``"group"`` (what it is a candidate for, e.g. the object; not shown to the
worker).
Answer ``{"grades": {item_id: 1..10}}``: every item graded, nothing else.
Aggregation (:func:`aggregate_grades`): mean grade with its interval per item, Bradley-Terry
strengths from the within-set orders as a second opinion, the best item per group,
unusable groups, and answers flagged as trivial work (the same grade for every item).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from django.utils.html import escape, format_html, format_html_join

from crowdplatform.media.signing import item_url
from crowdplatform.quality.grading import (
    BradleyTerry,
    best_per_group,
    grade_summary,
    needs_adjudication,
    trivial_grading,
)
from hits.kinds import KindValidationError, register
from hits.kinds.build import clean_grid, grid_html, reject_unknown
from hits.kinds.group import clean_id, clean_image_id, clean_url, images_resolve
from hits.kinds.rate import clean_scores

MIN_ITEMS, MAX_ITEMS = 4, 10
LOW, HIGH = 1, 10
MEDIA_KINDS = ("image", "animation", "video")
ITEM_KINDS = (*MEDIA_KINDS, "grid")
MAX_GROUP = 100
DEFAULT_CONFIG: dict[str, Any] = {"unusable_below": 6.0, "source_campaign": None}
#: Spread (max - min) of an item's grades above which a person should look at it.
MAX_SPREAD = 4.0


# --------------------------------------------------------------------------- pure helpers


def clean_config(config: Any) -> dict[str, Any]:
    if config is None:
        config = {}
    if not isinstance(config, dict):
        raise KindValidationError({"config": "must be an object"})
    reject_unknown(config, tuple(DEFAULT_CONFIG))
    out = {**DEFAULT_CONFIG, **config}
    threshold = out["unusable_below"]
    if (
        not isinstance(threshold, int | float)
        or isinstance(threshold, bool)
        or not LOW <= threshold <= HIGH
    ):
        raise KindValidationError({"unusable_below": f"must be a number from {LOW} to {HIGH}"})
    source = out["source_campaign"]
    if source is not None and (
        not isinstance(source, int) or isinstance(source, bool) or source < 1
    ):
        raise KindValidationError({"source_campaign": "must be a campaign id or null"})
    return {"unusable_below": float(threshold), "source_campaign": source}


def clean_item(item: Any, *, field: str) -> dict[str, Any]:
    """One item to grade, shape only (an ``image_id`` is looked up by
    :func:`payload_with_images`)."""
    if not isinstance(item, dict):
        raise KindValidationError(
            {field: 'must be {"id", "kind", and "image_id", "url" or "grid"}'}
        )
    kind = item.get("kind")
    if kind not in ITEM_KINDS:
        raise KindValidationError({f"{field}.kind": f"must be one of {', '.join(ITEM_KINDS)}"})
    content: tuple[str, ...] = {
        "grid": ("grid",),
        "video": ("url",),
    }.get(kind, ("image_id", "url"))
    reject_unknown(item, ("id", "kind", *content, "group"))
    out: dict[str, Any] = {"id": clean_id(item.get("id"), field=f"{field}.id"), "kind": kind}
    if kind == "grid":
        if "grid" not in item:
            raise KindValidationError({f"{field}.grid": "a grid item needs its grid"})
        out["grid"] = clean_grid(item["grid"], field=f"{field}.grid", limit=None)
    elif item.get("image_id") is not None:
        out["image_id"] = clean_image_id(item["image_id"], field=f"{field}.image_id")
    elif "url" in item:
        out["url"] = clean_url(item["url"], field=f"{field}.url")
    else:
        need = "its url" if kind == "video" else "its image_id (or a url)"
        key = "url" if kind == "video" else "image_id"
        raise KindValidationError({f"{field}.{key}": f"an item of kind {kind} needs {need}"})
    if "group" in item:
        group = item["group"]
        if not isinstance(group, str) or not group.strip() or len(group) > MAX_GROUP:
            raise KindValidationError(
                {f"{field}.group": f"must be a non-empty string of at most {MAX_GROUP} characters"}
            )
        out["group"] = group
    return out


def payload_with_images(
    payload: dict[str, Any],
    *,
    owner_client: Any = None,
    owner_user: Any = None,
    check_owner: bool = False,
) -> dict[str, Any]:
    """A shape-checked payload with the stored URL of every item given by ``image_id``."""
    refs = [
        (f"items[{i}].image_id", it["image_id"])
        for i, it in enumerate(payload["items"])
        if "image_id" in it
    ]
    if not refs:
        return payload
    urls = images_resolve(
        refs, owner_client=owner_client, owner_user=owner_user, check_owner=check_owner
    )
    return {
        "items": [
            {**it, "url": urls[it["image_id"]]} if "image_id" in it else it
            for it in payload["items"]
        ]
    }


def clean_payload(payload: Any) -> dict[str, Any]:
    if not isinstance(payload, dict):
        raise KindValidationError({"payload": "must be an object with items"})
    reject_unknown(payload, ("items",))
    items = payload.get("items")
    if not isinstance(items, list) or not MIN_ITEMS <= len(items) <= MAX_ITEMS:
        raise KindValidationError(
            {"items": f"must be a list of {MIN_ITEMS} to {MAX_ITEMS} items to grade"}
        )
    seen: set[str] = set()
    out = []
    for i, item in enumerate(items):
        cleaned = clean_item(item, field=f"items[{i}]")
        if cleaned["id"] in seen:
            raise KindValidationError({f"items[{i}].id": f"duplicate item id {cleaned['id']!r}"})
        seen.add(cleaned["id"])
        out.append(cleaned)
    return {"items": out}


def clean_answer(answer: Any, payload: Mapping[str, Any]) -> dict[str, Any]:
    """Every item of the payload graded with an integer 1..10; no other keys."""
    ids = [it["id"] for it in payload.get("items", [])]
    return clean_scores(
        answer,
        ids,
        key="grades",
        low=LOW,
        high=HIGH,
        noun="item",
        verb="grade",
        value_name="grade",
    )


def trivial_reason(answer: Mapping[str, Any]) -> str | None:
    """Why a graded set is trivial work (every item the same grade), or None."""
    return trivial_grading(dict(answer.get("grades") or {}))


def groups_of(payloads: Sequence[Mapping[str, Any]]) -> dict[str, str]:
    """Item id -> group over payloads; items without a group form the group ``"all"``."""
    out: dict[str, str] = {}
    for payload in payloads:
        for item in payload.get("items", []):
            out.setdefault(item["id"], item.get("group", "all"))
    return out


def aggregate_grades(
    answers: Sequence[Mapping[str, Any]],
    groups: Mapping[str, str],
    *,
    unusable_below: float = DEFAULT_CONFIG["unusable_below"],
    skip_trivial: bool = True,
) -> dict[str, Any]:
    """Mean grades, Bradley-Terry strengths, winners and unusable groups.

    Parameters
    ----------
    answers : sequence of cleaned answers ``{"grades": {item: grade}}``
        One per graded set.
    groups : mapping item id -> group
    unusable_below : float
        A group whose best mean is below this is unusable.
    skip_trivial : bool, default True
        Leave trivial answers (one grade for everything) out of the scores; they are
        listed under ``trivial`` either way.

    Returns
    -------
    dict
        ``items``: per item ``n``, ``mean``, ``std``, ``spread``, ``low``, ``high`` (95 %
        t interval) and ``bt`` (Bradley-Terry log-strength); ``winners``: per group
        ``item``, ``score`` (its mean) and ``unusable``; ``unusable``: the unusable groups;
        ``disagree``: items whose grades spread more than :data:`MAX_SPREAD`, widest first;
        ``trivial``: ``[{"answer": index, "reason": str}]``.
    """
    trivial = []
    used = []
    for i, answer in enumerate(answers):
        reason = trivial_reason(answer)
        if reason:
            trivial.append({"answer": i, "reason": reason})
            if skip_trivial:
                continue
        used.append({k: float(v) for k, v in (answer.get("grades") or {}).items()})
    if not used:
        return {"items": {}, "winners": {}, "unusable": [], "disagree": [], "trivial": trivial}
    summary = grade_summary(used, scale=(float(LOW), float(HIGH)))
    bt = BradleyTerry().fit(used, scale=(float(LOW), float(HIGH))).scores()
    items = {
        item: {
            "n": g.n,
            "mean": g.mean,
            "std": g.std,
            "spread": g.spread,
            "low": g.low,
            "high": g.high,
            "bt": bt[item],
        }
        for item, g in summary.items()
    }
    winners = best_per_group(
        summary, {i: groups.get(i, "all") for i in summary}, threshold=unusable_below
    )
    return {
        "items": items,
        "winners": {
            str(g): {"item": w.item, "score": w.score, "unusable": w.unusable}
            for g, w in winners.items()
        },
        "unusable": [str(g) for g, w in winners.items() if w.unusable],
        "disagree": needs_adjudication(summary, max_spread=MAX_SPREAD),
        "trivial": trivial,
    }


# --------------------------------------------------------------------------- rendering


def item_thumb(item: Mapping[str, Any], *, px: int = 72) -> str:
    """A small drawing of an item for the reviewer (no autoplaying video in the admin)."""
    if item.get("kind") == "grid":
        return grid_html(item["grid"], cell_px=max(4, px // 9))
    if item.get("kind") == "video":
        return format_html(
            '<a href="{}" target="_blank" rel="noopener" style="display:inline-block;width:{}px;'
            'text-align:center">▶ video</a>',
            item_url(item, "url"),
            px,
        )
    return format_html(
        '<img src="{}" alt="{}" width="{}" height="{}" loading="lazy" '
        'style="object-fit:contain;background:#eef0f4;border-radius:4px">',
        item_url(item, "url"),
        item.get("id", ""),
        px,
        px,
    )


def render_grades(answer: Mapping[str, Any], payload: Mapping[str, Any]) -> str:
    """One row per item: its drawing, a bar as long as the grade, the grade."""
    grades = answer.get("grades") or {}
    rows = format_html_join(
        "",
        '<div class="grade-answer-row" style="display:flex;align-items:center;gap:.6em;'
        'margin:3px 0">{}<span style="min-width:7em">{}. {}</span>'
        '<span style="display:inline-block;width:12em;background:#eef0f4;border-radius:3px">'
        '<span class="grade-bar" style="display:block;height:.9em;width:{}%;'
        'background:#3b4d8f;border-radius:3px"></span></span><strong>{}</strong></div>',
        (
            (
                item_thumb(item),
                n,
                item["id"],
                int(100 * grades[item["id"]] / HIGH) if item["id"] in grades else 0,
                grades.get(item["id"], "—"),
            )
            for n, item in enumerate(payload.get("items", []), start=1)
        ),
    )
    reason = trivial_reason(answer)
    note = format_html('<p style="color:#b33a3a">Trivial: {}</p>', reason) if reason else ""
    return format_html(
        '<div class="hit-answer hit-answer-grade" style="min-width:28em">{}{}</div>', rows, note
    )


# --------------------------------------------------------------------------- the kind


class GradeKind:
    name = "grade"
    #: The settings the admin renders as form fields (type and default from the config).
    config_schema: dict[str, dict[str, Any]] = {
        "unusable_below": {
            "help": "A group whose best mean grade is below this is reported unusable.",
            "min": LOW,
            "max": HIGH,
        },
    }
    label = "Grade a set of items side by side (1 bad … 10 perfect)"
    template = "hits/kinds/grade.html"

    def validate_config(self, config: dict[str, Any]) -> dict[str, Any]:
        return clean_config(config)

    def validate_payload(self, payload: Any, config: dict[str, Any]) -> dict[str, Any]:
        """Shape, then the images named by ``image_id`` must exist (URLs filled in)."""
        return payload_with_images(clean_payload(payload))

    def validate_payload_for_owner(
        self,
        payload: Any,
        config: dict[str, Any],
        *,
        owner_client: Any = None,
        owner_user: Any = None,
    ) -> dict[str, Any]:
        """:meth:`validate_payload`, and every image must be the campaign owner's."""
        return payload_with_images(
            clean_payload(payload),
            owner_client=owner_client,
            owner_user=owner_user,
            check_owner=True,
        )

    def validate_answer(
        self, answer: Any, payload: dict[str, Any], config: dict[str, Any]
    ) -> dict[str, Any]:
        return clean_answer(answer, payload)

    def render_answer(self, answer: dict[str, Any], payload: dict[str, Any]) -> str:
        if not isinstance(answer, dict):
            return escape("(no answer)")
        return render_grades(answer, payload)

    def aggregate(
        self,
        payload: dict[str, Any],
        answers: list[dict[str, Any]],
        config: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        cfg = clean_config(config or {})
        return aggregate_grades(answers, groups_of([payload]), unusable_below=cfg["unusable_below"])

    def trivial_reason(
        self, answer: dict[str, Any], payload: dict[str, Any], gold_answer: dict[str, Any] | None
    ) -> str | None:
        return trivial_reason(answer)

    def example_config(self) -> dict[str, Any]:
        return clean_config({})

    def example_payloads(self) -> list[dict[str, Any]]:
        """Four towers of 1..4 blocks: the demo's grade HIT (no images needed)."""
        items = []
        for n in range(1, 5):
            cells = [0] * 81
            for row in range(n):
                cells[(8 - row) * 9 + 4] = 1 + row % 4
            items.append({"id": f"demo:tower:{n}", "kind": "grid", "grid": cells, "group": "tower"})
        return [clean_payload({"items": items})]


KIND = register(GradeKind())
