"""The ``outline`` HIT kind: outline the objects in an image, name each one (seed 002 §III-C).

"We require each worker to draw at least one outline in an image and type the name of
that object. When no further outlines are possible, the worker marks the *all done* flag
and the image is not considered for further annotation."

Config (campaign inputs, all optional, defaults in :data:`DEFAULT_CONFIG`):

- ``min_area``: smallest polygon area accepted, in square pixels;
- ``all_done_rule``: ``"one"`` (one worker saying all done takes the image out of the pool,
  the seed's rule) or ``"majority"`` (more than half of the last ``all_done_k`` answers for
  the image);
- ``all_done_k``: the window of the majority rule;
- ``match_iou``: the mean IoU at which outlines of different workers count as one object
  (the consensus of :class:`~crowdplatform.quality.geometry.OutlineConsensus`);
- ``gold_iou``: the IoU a worker's outline needs with a reference object of a gold HIT;
- ``max_rounds``: how many HITs one image gets at most (each re-post is a round).

Payload ``{"image_id": int, "width": int, "height": int, "image_url": str,
"outlines_so_far": [{"name": str, "points": [[x, y], ...]}, ...]}``. The image must exist in
:mod:`crowdplatform.media`; ``width``/``height`` may be left out (they are taken from the
image) and, when given, must be the image's; ``image_url`` is always the stored image's URL
(a given one is replaced, so a HIT never sends workers elsewhere). ``outlines_so_far`` are
the objects already outlined (shown, not editable); they are checked for shape and place
only, since consensus outlines traced from masks may touch themselves.

*Who may use the image*: :meth:`OutlineKind.validate_payload` receives no campaign owner,
so it checks existence and size only. :meth:`OutlineKind.validate_payload_for_owner` adds
the owner rule (a robot may reference only images it uploaded; a requester the images of
their robots) for the campaign services to call.

Answer ``{"polygons": [{"name": str, "points": [[x, y], ...]}, ...], "all_done": bool}``:
at least one polygon unless ``all_done``; each polygon at least 3 vertices inside the
image, not self-intersecting, at least ``min_area`` px² (see
:func:`crowdplatform.quality.geometry.validate_polygon`), with a name. Errors name the
polygon and the vertex, counted from 0: ``polygons[1].points[3]``; polygon-wide problems
name ``polygons[1].points``. Coordinates are continuous image coordinates (COCO's), rounded
to 1/100 pixel.

Aggregation: the approved answers of one HIT are merged by ``OutlineConsensus`` into
objects with a consensus mask (COCO RLE, :func:`crowdplatform.quality.coco.encode`), a
name (the most common), the agreement (mean IoU of the members with the consensus) and
the support (how many workers outlined it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from django.utils.html import escape, format_html, format_html_join
from django.utils.safestring import SafeString, mark_safe
from scipy.optimize import linear_sum_assignment

from crowdplatform.media.models import Image, ImageUpload
from crowdplatform.media.signing import item_url, media_reference
from crowdplatform.quality import coco
from crowdplatform.quality.geometry import (
    DEFAULT_MIN_AREA,
    ConsensusObject,
    OutlineConsensus,
    PolygonError,
    image_done,
    iou,
    mask_to_polygons,
    rasterize_polygon,
    validate_polygon,
)
from hits.kinds import KindValidationError, register
from hits.kinds.build import clean_text, reject_unknown

MAX_NAME = 60
MAX_POLYGONS = 50
MAX_VERTICES = 400
MAX_OUTLINES_SO_FAR = 200
#: Decimal places kept of every coordinate (1/100 pixel).
COORD_DECIMALS = 2
RULES = ("one", "majority")
DEFAULT_CONFIG: dict[str, Any] = {
    "min_area": DEFAULT_MIN_AREA,
    "all_done_rule": "one",
    "all_done_k": 3,
    "match_iou": 0.5,
    "gold_iou": 0.7,
    "max_rounds": 10,
}
#: Colours of the polygons on the page and in the review (cycled).
PALETTE = ("#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#42d4f4", "#f032e6", "#9a6324")
#: Name given to a consensus object nobody named (cannot happen for validated answers).
UNNAMED = "object"


# --------------------------------------------------------------------------- config


def _number(value: Any, *, field: str, low: float, high: float, integer: bool = False) -> Any:
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if ok and integer and not (isinstance(value, int) or float(value).is_integer()):
        ok = False
    if not ok or not math.isfinite(float(value)) or not low <= float(value) <= high:
        kind = "an integer" if integer else "a number"
        raise KindValidationError({field: f"must be {kind} from {low:g} to {high:g}"})
    return int(value) if integer else float(value)


def clean_config(config: Any) -> dict[str, Any]:
    """The campaign inputs with defaults filled in (see :data:`DEFAULT_CONFIG`)."""
    if config is None:
        config = {}
    if not isinstance(config, dict):
        raise KindValidationError({"config": "must be an object"})
    reject_unknown(config, tuple(DEFAULT_CONFIG))
    out = {**DEFAULT_CONFIG, **config}
    out["min_area"] = _number(out["min_area"], field="min_area", low=0, high=1e8)
    if out["all_done_rule"] not in RULES:
        raise KindValidationError({"all_done_rule": f"must be one of {', '.join(RULES)}"})
    out["all_done_k"] = _number(out["all_done_k"], field="all_done_k", low=1, high=25, integer=True)
    out["match_iou"] = _number(out["match_iou"], field="match_iou", low=0.05, high=1)
    out["gold_iou"] = _number(out["gold_iou"], field="gold_iou", low=0.05, high=1)
    out["max_rounds"] = _number(
        out["max_rounds"], field="max_rounds", low=1, high=100, integer=True
    )
    return out


# --------------------------------------------------------------------------- payload


def _points(value: Any, *, field: str, max_vertices: int = MAX_VERTICES) -> list[list[float]]:
    """``[[x, y], ...]`` of finite numbers rounded to :data:`COORD_DECIMALS`, else an error
    naming ``field`` or ``field[i]``."""
    if not isinstance(value, list | tuple):
        raise KindValidationError({field: "must be a list of [x, y] vertices"})
    if len(value) > max_vertices:
        raise KindValidationError({field: f"at most {max_vertices} vertices (got {len(value)})"})
    out = []
    for i, vertex in enumerate(value):
        if (
            not isinstance(vertex, list | tuple)
            or len(vertex) != 2
            or not all(isinstance(c, int | float) and not isinstance(c, bool) for c in vertex)
            or not all(math.isfinite(float(c)) for c in vertex)
        ):
            raise KindValidationError({f"{field}[{i}]": "must be [x, y] with two finite numbers"})
        out.append(
            [round(float(vertex[0]), COORD_DECIMALS), round(float(vertex[1]), COORD_DECIMALS)]
        )
    return out


def _name(value: Any, *, field: str) -> str:
    return clean_text(value, field=field, max_length=MAX_NAME, required=True, what="a name")


def clean_outlines_so_far(value: Any, width: int, height: int) -> list[dict[str, Any]]:
    """Objects already outlined: named, at least 3 vertices, inside the image."""
    if value is None:
        return []
    if not isinstance(value, list) or len(value) > MAX_OUTLINES_SO_FAR:
        raise KindValidationError(
            {"outlines_so_far": f"must be a list of at most {MAX_OUTLINES_SO_FAR} outlines"}
        )
    out = []
    for i, item in enumerate(value):
        field = f"outlines_so_far[{i}]"
        if not isinstance(item, dict):
            raise KindValidationError({field: 'must be {"name": str, "points": [[x, y], ...]}'})
        extra = sorted(set(item) - {"name", "points"})
        if extra:
            raise KindValidationError({f"{field}.{extra[0]}": "unknown field (name, points)"})
        name = _name(item.get("name"), field=f"{field}.name")
        points = _points(item.get("points"), field=f"{field}.points", max_vertices=4 * MAX_VERTICES)
        if len(points) < 3:
            raise KindValidationError({f"{field}.points": "needs at least 3 vertices"})
        for j, (x, y) in enumerate(points):
            if not (0 <= x <= width and 0 <= y <= height):
                raise KindValidationError(
                    {
                        f"{field}.points[{j}]": f"({x:g}, {y:g}) is outside the {width}×{height} image"
                    }
                )
        out.append({"name": name, "points": points})
    return out


def clean_payload_shape(payload: Any) -> dict[str, Any]:
    """The payload's fields checked without the database (the image is looked up later)."""
    if not isinstance(payload, dict):
        raise KindValidationError({"payload": "must be an object with image_id"})
    reject_unknown(payload, ("image_id", "width", "height", "image_url", "outlines_so_far"))
    image_id = payload.get("image_id")
    if not isinstance(image_id, int) or isinstance(image_id, bool) or image_id < 1:
        raise KindValidationError({"image_id": "must be the id of an uploaded image"})
    out: dict[str, Any] = {"image_id": image_id}
    for side in ("width", "height"):
        if payload.get(side) is not None:
            out[side] = _number(payload[side], field=side, low=1, high=100_000, integer=True)
    url = payload.get("image_url")
    if url is not None and not isinstance(url, str):
        raise KindValidationError({"image_url": "must be a string"})
    out["outlines_so_far"] = payload.get("outlines_so_far")
    return out


def clean_payload(
    payload: Any, *, image_width: int, image_height: int, image_url: str
) -> dict[str, Any]:
    """The payload for an image of the given size and URL (looked up by the caller)."""
    shape = clean_payload_shape(payload)
    for side, real in (("width", image_width), ("height", image_height)):
        if side in shape and shape[side] != real:
            raise KindValidationError(
                {side: f"is {shape[side]} but image {shape['image_id']} is {real} px {side}"}
            )
    return {
        "image_id": shape["image_id"],
        "width": int(image_width),
        "height": int(image_height),
        "image_url": image_url,
        "outlines_so_far": clean_outlines_so_far(
            shape["outlines_so_far"], int(image_width), int(image_height)
        ),
    }


# --------------------------------------------------------------------------- answer


def _polygon_field(error: PolygonError) -> str:
    base = f"polygons[{error.polygon}].points"
    return base if error.vertex is None else f"{base}[{error.vertex}]"


def clean_answer(
    answer: Any, payload: Mapping[str, Any], config: Mapping[str, Any]
) -> dict[str, Any]:
    """A worker's outlines. Returns ``{"polygons": [{"name", "points"}], "all_done": bool}``."""
    if not isinstance(answer, dict):
        raise KindValidationError({"answer": "must be an object with polygons and all_done"})
    reject_unknown(answer, ("polygons", "all_done"))
    all_done = answer.get("all_done", False)
    if not isinstance(all_done, bool):
        raise KindValidationError({"all_done": "must be true or false"})
    polygons = answer.get("polygons", [])
    if not isinstance(polygons, list):
        raise KindValidationError({"polygons": "must be a list of {name, points}"})
    if len(polygons) > MAX_POLYGONS:
        raise KindValidationError({"polygons": f"at most {MAX_POLYGONS} outlines per answer"})
    if not polygons and not all_done:
        raise KindValidationError(
            {"polygons": "outline at least one object, or tick “all done” if nothing is left"}
        )
    width, height = int(payload["width"]), int(payload["height"])
    min_area = float(config.get("min_area", DEFAULT_MIN_AREA))
    out = []
    for i, polygon in enumerate(polygons):
        if not isinstance(polygon, dict):
            raise KindValidationError({f"polygons[{i}]": 'must be {"name": str, "points": [...]}'})
        extra = sorted(set(polygon) - {"name", "points"})
        if extra:
            raise KindValidationError({f"polygons[{i}].{extra[0]}": "unknown field (name, points)"})
        points = _points(polygon.get("points"), field=f"polygons[{i}].points")
        try:
            checked = validate_polygon(points, width, height, min_area=min_area, index=i)
        except PolygonError as error:
            raise KindValidationError({_polygon_field(error): str(error)}) from None
        name = _name(polygon.get("name"), field=f"polygons[{i}].name")
        out.append({"name": name, "points": checked.tolist()})
    return {"polygons": out, "all_done": all_done}


# --------------------------------------------------------------------------- consensus


def consensus_of(
    payload: Mapping[str, Any],
    answers: Sequence[Mapping[str, Any]],
    *,
    match_iou: float = DEFAULT_CONFIG["match_iou"],
    min_support: int = 1,
    sample_weight: Sequence[float] | None = None,
) -> list[ConsensusObject]:
    """Objects found in one HIT's answers (most supported first).

    Parameters
    ----------
    payload : mapping
        The HIT's payload (``width``, ``height``).
    answers : sequence of mapping
        Cleaned answers, one per worker.
    match_iou : float
        ``OutlineConsensus(min_iou=...)``.
    min_support : int
        Objects outlined by fewer workers are left out.
    sample_weight : sequence of float, optional
        Worker weights for the pixel vote (skill).
    """
    shape = (int(payload["height"]), int(payload["width"]))
    outlines = [[p["points"] for p in a.get("polygons") or []] for a in answers]
    names = [[p.get("name") for p in a.get("polygons") or []] for a in answers]
    if not any(outlines):
        return []
    model = OutlineConsensus(min_iou=match_iou, min_support=min_support)
    model.fit(outlines, shape, names=names, sample_weight=sample_weight)
    return list(model.objects_)


def new_objects(
    objects: Sequence[ConsensusObject],
    known_masks: Sequence[np.ndarray],
    *,
    match_iou: float = DEFAULT_CONFIG["match_iou"],
) -> list[ConsensusObject]:
    """``objects`` minus those that overlap a known mask with IoU ≥ ``match_iou`` (an object
    outlined again in a later round) or an earlier object of the list."""
    kept: list[ConsensusObject] = []
    masks = list(known_masks)
    for obj in objects:
        mask = obj.mask
        if any(iou(mask, other) >= match_iou for other in masks):
            continue
        kept.append(obj)
        masks.append(mask)
    return kept


def outline_of(obj: ConsensusObject, *, tolerance: float = 1.0) -> list[list[float]] | None:
    """The consensus mask's largest part as a polygon (for ``outlines_so_far``), or None."""
    parts = mask_to_polygons(obj.mask, tolerance=tolerance)
    if not parts:
        return None
    return [[round(float(x), COORD_DECIMALS), round(float(y), COORD_DECIMALS)] for x, y in parts[0]]


def outlines_mask(
    outlines: Sequence[Mapping[str, Any]], height: int, width: int
) -> list[np.ndarray]:
    """Masks of ``outlines_so_far`` entries."""
    return [rasterize_polygon(o["points"], height, width) for o in outlines]


def image_objects(
    rounds: Sequence[tuple[Mapping[str, Any], Sequence[Mapping[str, Any]]]],
    *,
    match_iou: float = DEFAULT_CONFIG["match_iou"],
) -> list[ConsensusObject]:
    """Every object found so far in one image, over its HITs (rounds) in order.

    Each round's answers are merged by :func:`consensus_of`; an object that overlaps one
    known before (the first round's ``outlines_so_far`` or an object of an earlier round)
    with IoU ≥ ``match_iou`` is the same object outlined again and is left out.

    Parameters
    ----------
    rounds : sequence of (payload, answers)
        The image's HITs, oldest first, each with its approved answers.
    match_iou : float

    Returns
    -------
    list of ConsensusObject
        The workers' objects, oldest round first (``outlines_so_far`` given with the first
        HIT are not included: they are not the workers' work).
    """
    if not rounds:
        return []
    first = rounds[0][0]
    height, width = int(first["height"]), int(first["width"])
    known = outlines_mask(first.get("outlines_so_far") or [], height, width)
    found: list[ConsensusObject] = []
    for payload, answers in rounds:
        fresh = new_objects(
            consensus_of(payload, answers, match_iou=match_iou),
            known + [o.mask for o in found],
            match_iou=match_iou,
        )
        found.extend(fresh)
    return found


def next_outlines_so_far(
    rounds: Sequence[tuple[Mapping[str, Any], Sequence[Mapping[str, Any]]]],
    *,
    match_iou: float = DEFAULT_CONFIG["match_iou"],
) -> list[dict[str, Any]]:
    """``outlines_so_far`` for the image's next HIT: the first HIT's, then every consensus
    object found since, traced back into a polygon (:func:`outline_of`)."""
    if not rounds:
        return []
    out = [dict(o) for o in rounds[0][0].get("outlines_so_far") or []]
    for obj in image_objects(rounds, match_iou=match_iou):
        points = outline_of(obj)
        if points is not None and len(out) < MAX_OUTLINES_SO_FAR:
            out.append({"name": obj.name or UNNAMED, "points": points})
    return out


def object_json(obj: ConsensusObject) -> dict[str, Any]:
    """A consensus object as JSON: COCO RLE mask, box, area, name, agreement, support."""
    mask = obj.mask
    return {
        "name": obj.name or UNNAMED,
        "support": obj.support,
        "agreement": round(obj.agreement, 4),
        "area": obj.area,
        "bbox": coco.bbox(mask),
        "mask": coco.encode(mask),
        "members": [list(m) for m in obj.members],
    }


def aggregate_outlines(
    payload: Mapping[str, Any],
    answers: Sequence[Mapping[str, Any]],
    *,
    config: Mapping[str, Any] | None = None,
    sample_weight: Sequence[float] | None = None,
) -> dict[str, Any]:
    """Consensus objects of one HIT and what the all-done rule says about its answers."""
    cfg = {**DEFAULT_CONFIG, **(config or {})}
    objects = consensus_of(
        payload, answers, match_iou=float(cfg["match_iou"]), sample_weight=sample_weight
    )
    flags = [bool(a.get("all_done")) for a in answers]
    return {
        "image_id": payload.get("image_id"),
        "width": payload.get("width"),
        "height": payload.get("height"),
        "answers": len(answers),
        "all_done": flags,
        "done": image_done(flags, rule=cfg["all_done_rule"], k=int(cfg["all_done_k"])),
        "objects": [object_json(o) for o in objects],
    }


# --------------------------------------------------------------------------- gold


def _canvas(*polygon_lists: Sequence[Mapping[str, Any]]) -> tuple[int, int]:
    """(height, width) covering every vertex (answers carry no image size)."""
    xs = [p[0] for polys in polygon_lists for poly in polys for p in poly["points"]]
    ys = [p[1] for polys in polygon_lists for poly in polys for p in poly["points"]]
    return (math.ceil(max(ys, default=0)) + 1, math.ceil(max(xs, default=0)) + 1)


def gold_matches(
    answer: Mapping[str, Any], gold_answer: Mapping[str, Any], *, threshold: float
) -> bool:
    """Is a worker's outline answer right on a gold HIT?

    Every polygon the worker drew must match a distinct reference object with IoU ≥
    ``threshold`` (one-to-one, Hungarian assignment on the IoU). Workers need not outline
    every object (one is the minimum), but "all done" is right only when every reference
    object was outlined (or the reference has none and says all done).
    """
    mine = list(answer.get("polygons") or [])
    ref = list(gold_answer.get("polygons") or [])
    claims_done = bool(answer.get("all_done"))
    if not ref:
        return not mine and claims_done == bool(gold_answer.get("all_done", True))
    if not mine:
        return False
    height, width = _canvas(mine, ref)
    mine_masks = [rasterize_polygon(p["points"], height, width) for p in mine]
    ref_masks = [rasterize_polygon(p["points"], height, width) for p in ref]
    scores = np.array([[iou(a, b) for b in ref_masks] for a in mine_masks])
    rows, cols = linear_sum_assignment(-scores)
    matched = int(np.count_nonzero(scores[rows, cols] >= threshold))
    if matched < len(mine):
        return False
    return not claims_done or matched == len(ref)


# --------------------------------------------------------------------------- rendering


def _colour(i: int) -> str:
    return PALETTE[i % len(PALETTE)]


def _points_attr(points: Sequence[Sequence[float]]) -> str:
    return " ".join(f"{float(x):g},{float(y):g}" for x, y in points)


def svg_html(
    payload: Mapping[str, Any],
    polygons: Sequence[Mapping[str, Any]],
    *,
    max_width: int = 560,
    css_class: str = "outline-review",
) -> SafeString:
    """The image with ``outlines_so_far`` (grey, dashed) and ``polygons`` (coloured, named)
    drawn over it, as an inline SVG in image coordinates."""
    width, height = int(payload.get("width") or 1), int(payload.get("height") or 1)
    stroke = max(width, height) / 300
    old = format_html_join(
        "",
        '<polygon points="{}" fill="none" stroke="#7d8596" stroke-width="{}" '
        'stroke-dasharray="{} {}"><title>{}</title></polygon>',
        (
            (
                _points_attr(o["points"]),
                stroke,
                3 * stroke,
                2 * stroke,
                f"already outlined: {o['name']}",
            )
            for o in payload.get("outlines_so_far") or []
        ),
    )
    new = format_html_join(
        "",
        '<polygon class="outline-answer-polygon" data-name="{}" points="{}" fill="{}" '
        'fill-opacity="0.25" stroke="{}" stroke-width="{}"><title>{}. {}</title></polygon>',
        (
            (p["name"], _points_attr(p["points"]), _colour(i), _colour(i), stroke, i + 1, p["name"])
            for i, p in enumerate(polygons)
        ),
    )
    image = ""
    if payload.get("image_url"):
        image = format_html(
            '<image href="{}" x="0" y="0" width="{}" height="{}" preserveAspectRatio="none"/>',
            item_url(dict(payload), "image_url"),
            width,
            height,
        )
    return format_html(
        '<svg class="{}" xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {} {}" role="img" '
        'aria-label="{}" style="max-width:{}px;width:100%;height:auto;background:#eef0f4;'
        'display:block">{}{}{}</svg>',
        css_class,
        width,
        height,
        f"{len(polygons)} outline(s) over image {payload.get('image_id')}",
        max_width,
        image,
        old,
        new,
    )


def render_outlines(answer: Mapping[str, Any], payload: Mapping[str, Any]) -> str:
    polygons = list(answer.get("polygons") or [])
    legend = format_html_join(
        "",
        '<li><span style="display:inline-block;width:.9em;height:.9em;background:{};'
        'vertical-align:middle;margin-right:.3em"></span>{}. {} ({} vertices)</li>',
        ((_colour(i), i + 1, p["name"], len(p["points"])) for i, p in enumerate(polygons)),
    )
    done = (
        format_html("<p><strong>{}</strong></p>", "All done: nothing further to outline.")
        if answer.get("all_done")
        else ""
    )
    return format_html(
        '<div class="hit-answer hit-answer-outline" style="min-width:24em">{}{}'
        '<ul style="list-style:none;padding:0;margin:.4em 0">{}</ul></div>',
        svg_html(payload, polygons),
        done,
        legend or mark_safe("<li>(no outlines)</li>"),  # noqa: S308 - a constant
    )


# --------------------------------------------------------------------------- the kind


class OutlineKind:
    name = "outline"
    #: The settings the admin renders as form fields (type and default from the config).
    config_schema: dict[str, dict[str, Any]] = {
        "min_area": {"help": "Smallest polygon area accepted, in square pixels.", "min": 0},
        "all_done_rule": {
            "help": "one: one worker's all done takes the image out of the pool (the seed's "
            "rule); majority: more than half of the last k answers.",
            "choices": RULES,
        },
        "all_done_k": {"help": "k, the window of the majority rule.", "min": 1, "max": 25},
        "match_iou": {
            "help": "Mean IoU at which outlines of different workers are one object.",
            "min": 0.05,
            "max": 1,
        },
        "gold_iou": {
            "help": "IoU an outline needs with a reference object of a gold HIT.",
            "min": 0.05,
            "max": 1,
        },
        "max_rounds": {"help": "HITs one image gets at most (each re-post is a round).", "min": 1},
    }
    free_form_answers = True  # identical outlines from two accounts are suspicious
    label = "Outline objects in an image (polygons, named)"
    template = "hits/kinds/outline.html"

    def validate_config(self, config: dict[str, Any]) -> dict[str, Any]:
        return clean_config(config)

    def validate_payload(self, payload: Any, config: dict[str, Any]) -> dict[str, Any]:
        """Shape, then the image: it must exist (and match ``width``/``height`` if given).

        The campaign's owner is not known here: see :meth:`validate_payload_for_owner`.
        """
        shape = clean_payload_shape(payload)
        image = Image.objects.filter(pk=shape["image_id"]).first()
        if image is None:
            raise KindValidationError({"image_id": f"no image with id {shape['image_id']}"})
        return clean_payload(
            payload,
            image_width=image.width,
            image_height=image.height,
            image_url=media_reference(image.file.name),
        )

    def validate_payload_for_owner(
        self,
        payload: Any,
        config: dict[str, Any],
        *,
        owner_client: Any = None,
        owner_user: Any = None,
    ) -> dict[str, Any]:
        """:meth:`validate_payload`, and the image must be the owner's.

        A robot client may reference only images it uploaded (``ImageUpload``); a requester
        the images uploaded by any of their robot clients (the images their admin shows);
        a superuser any image. Another owner's image is refused as if it did not exist.
        """
        cleaned = self.validate_payload(payload, config)
        uploads = ImageUpload.objects.filter(image_id=cleaned["image_id"])
        if owner_client is not None:
            allowed = uploads.filter(client=owner_client).exists()
        elif owner_user is not None:
            allowed = (
                bool(getattr(owner_user, "is_superuser", False))
                or uploads.filter(client__owner=owner_user).exists()
            )
        else:
            allowed = False
        if not allowed:
            raise KindValidationError({"image_id": f"no image with id {cleaned['image_id']}"})
        return cleaned

    def validate_answer(
        self, answer: Any, payload: dict[str, Any], config: dict[str, Any]
    ) -> dict[str, Any]:
        return clean_answer(answer, payload, clean_config(config))

    def render_answer(self, answer: dict[str, Any], payload: dict[str, Any]) -> str:
        if not isinstance(answer, dict):
            return escape("(no answer)")
        return render_outlines(answer, payload)

    def aggregate(
        self,
        payload: dict[str, Any],
        answers: list[dict[str, Any]],
        config: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        return aggregate_outlines(payload, answers, config=config)

    def gold_match(
        self,
        answer: dict[str, Any],
        gold_answer: dict[str, Any],
        config: dict[str, Any] | None = None,
    ) -> bool:
        """Each outline matches a reference object by IoU ≥ ``config["gold_iou"]``."""
        threshold = float(clean_config(config or {})["gold_iou"])
        return gold_matches(answer, gold_answer, threshold=threshold)

    def trivial_reason(
        self, answer: dict[str, Any], payload: dict[str, Any], gold_answer: dict[str, Any] | None
    ) -> str | None:
        """*All done* with no outline, on a gold image whose reference has objects (without
        a reference an empty image is a fair answer)."""
        if gold_answer is None or (answer or {}).get("polygons"):
            return None
        wanted = len(gold_answer.get("polygons") or [])
        if not wanted:
            return None
        return (
            f"no outline drawn and all done ticked, but the image has {wanted} "
            f"object{'s' if wanted != 1 else ''} to outline"
        )


KIND = register(OutlineKind())
