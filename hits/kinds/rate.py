"""The ``rate`` HIT kind: rate ten block models of one class from 1 (poor) to 5 (excellent).

Seed 000 §III-C / §V-B: the crowd rates ten models of the same class at a time; the
ratings, averaged and normalised, are the crowd-satisfaction score the imitation search
uses (``sd`` score, eq. 3).

Payload ``{"class_name": str, "models": [{"id": str, "grid": [81 ints 0..4]}, ...]}`` with
one to :data:`MAX_MODELS` (normally ten) models with distinct ids; an id is normally a
``Demonstration.key`` (``"assignment:<id>"``) from :mod:`hits.datasets`.
Answer ``{"ratings": {model_id: 1..5}}``: every model rated, nothing else.
Aggregation per model: mean rating, ``normalised = (mean - 1) / 4`` in [0, 1], count.

Config (optional) ``{"gold_tolerance": number >= 0, "gold_min_share": number in [0, 1]}``:
a gold HIT is passed when at least ``gold_min_share`` (default 0.8, i.e. 8 of 10) of the
ratings are within ``gold_tolerance`` (default 1) of the gold ratings
(:func:`crowdplatform.quality.spam.ratings_match`). Comparing all ten exactly declared
honest raters spammers. Dynamic overlap uses each answer's ratings in model order
(:meth:`RateKind.rating_vector`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from django.utils.html import escape, format_html, format_html_join

from crowdplatform.core.text import text_problem
from crowdplatform.quality.spam import ratings_match
from hits.kinds import KindValidationError, register
from hits.kinds.build import MAX_CLASS_NAME, clean_grid, clean_text, grid_html, reject_unknown

MAX_MODELS = 10
MAX_ID = 100
LOW, HIGH = 1, 5
LABELS = {1: "poor", 2: "fair", 3: "good", 4: "very good", 5: "excellent"}
GOLD_TOLERANCE = 1
GOLD_MIN_SHARE = 0.8


# --------------------------------------------------------------------------- pure helpers


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if value == value and abs(value) != float("inf") else None


def clean_config(config: Any) -> dict[str, Any]:
    """The rate kind's only inputs are its tolerant gold rule (module doc)."""
    if config in (None, {}):
        return {}
    if not isinstance(config, dict):
        raise KindValidationError({"config": "must be an object"})
    reject_unknown(config, ("gold_tolerance", "gold_min_share"))
    out: dict[str, Any] = {}
    if "gold_tolerance" in config:
        tolerance = _number(config["gold_tolerance"])
        if tolerance is None or not 0 <= tolerance <= HIGH - LOW:
            raise KindValidationError(
                {"gold_tolerance": f"must be a number from 0 to {HIGH - LOW} (rating steps)"}
            )
        out["gold_tolerance"] = config["gold_tolerance"]
    if "gold_min_share" in config:
        share = _number(config["gold_min_share"])
        if share is None or not 0 < share <= 1:
            raise KindValidationError(
                {"gold_min_share": "must be a share above 0 and at most 1 (0.8: 8 of 10)"}
            )
        out["gold_min_share"] = config["gold_min_share"]
    return out


def clean_payload(payload: Any) -> dict[str, Any]:
    if not isinstance(payload, dict):
        raise KindValidationError({"payload": "must be an object with class_name and models"})
    reject_unknown(payload, ("class_name", "models"))
    class_name = clean_text(
        payload.get("class_name"),
        field="class_name",
        max_length=MAX_CLASS_NAME,
        required=True,
        what="the class name",
    )
    models = payload.get("models")
    if not isinstance(models, list) or not 1 <= len(models) <= MAX_MODELS:
        raise KindValidationError({"models": f"must be a list of 1 to {MAX_MODELS} models"})
    seen: set[str] = set()
    out = []
    for i, model in enumerate(models):
        if not isinstance(model, dict) or set(model) != {"id", "grid"}:
            raise KindValidationError({f"models[{i}]": 'must be {"id": str, "grid": [81 ints]}'})
        model_id = model["id"]
        if not isinstance(model_id, str) or not model_id.strip() or len(model_id) > MAX_ID:
            raise KindValidationError(
                {f"models[{i}].id": f"must be a non-empty string of at most {MAX_ID} characters"}
            )
        if (problem := text_problem(model_id)) is not None:
            raise KindValidationError({f"models[{i}].id": problem})
        if model_id in seen:
            raise KindValidationError({f"models[{i}].id": f"duplicate model id {model_id!r}"})
        seen.add(model_id)
        grid = clean_grid(model["grid"], field=f"models[{i}].grid", limit=None)
        out.append({"id": model_id, "grid": grid})
    return {"class_name": class_name, "models": out}


def _score(value: Any, low: int, high: int) -> int | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value if low <= value <= high else None
    if isinstance(value, str) and value.strip().isascii() and value.strip().isdigit():
        return _score(int(value.strip()), low, high)
    return None


def clean_scores(
    answer: Any,
    ids: Sequence[str],
    *,
    key: str,
    low: int,
    high: int,
    noun: str,
    verb: str,
    value_name: str,
) -> dict[str, Any]:
    """``{key: {id: int}}`` with every id scored ``low..high`` and no other keys; errors
    name the field (``ratings[<id>]``). Shared by the rate and grade kinds."""
    if not isinstance(answer, dict):
        raise KindValidationError({"answer": f"must be an object with {key}"})
    reject_unknown(answer, (key,))
    scores = answer.get(key)
    if not isinstance(scores, dict):
        raise KindValidationError({key: f"must map each {noun} id to a {value_name} {low}..{high}"})
    unknown = sorted(set(scores) - set(ids))
    if unknown:
        raise KindValidationError({f"{key}[{unknown[0]}]": f"not a {noun} of this HIT"})
    out: dict[str, int] = {}
    for n, item_id in enumerate(ids, start=1):
        if item_id not in scores:
            raise KindValidationError({f"{key}[{item_id}]": f"{verb} {noun} {n} ({low}..{high})"})
        value = _score(scores[item_id], low, high)
        if value is None:
            raise KindValidationError(
                {
                    f"{key}[{item_id}]": f"{noun} {n}: the {value_name} must be an integer "
                    f"{low}..{high}"
                }
            )
        out[item_id] = value
    return {key: out}


def clean_answer(answer: Any, payload: dict[str, Any]) -> dict[str, Any]:
    """Every model of the payload rated with an integer 1..5; no other keys."""
    ids = [m["id"] for m in payload.get("models", [])]
    return clean_scores(
        answer,
        ids,
        key="ratings",
        low=LOW,
        high=HIGH,
        noun="model",
        verb="rate",
        value_name="rating",
    )


def satisfaction(values: Sequence[int]) -> dict[str, float | int]:
    """Mean rating, normalised ``(mean - 1) / 4`` and count of some ratings (not empty)."""
    if not values:
        raise ValueError("no ratings")
    mean = sum(values) / len(values)
    return {"mean": mean, "normalised": (mean - LOW) / (HIGH - LOW), "count": len(values)}


def collect_ratings(answers: Iterable[Mapping[str, Any]]) -> dict[str, list[int]]:
    """Ratings per model id over cleaned answers (in first-seen order)."""
    per_model: dict[str, list[int]] = {}
    for answer in answers:
        for model_id, value in (answer.get("ratings") or {}).items():
            rating = _score(value, LOW, HIGH)
            if rating is not None:
                per_model.setdefault(str(model_id), []).append(rating)
    return per_model


def aggregate_ratings(answers: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    per_model = collect_ratings(answers)
    return {"models": {model_id: satisfaction(v) for model_id, v in per_model.items()}}


def rated_models_html(payload: Mapping[str, Any], ratings: Mapping[str, Any]) -> str:
    """Each model of the payload drawn, with its number, id and rating (the rate and
    compare kinds' review)."""
    return format_html_join(
        "",
        '<figure style="display:inline-block;vertical-align:top;width:8.5em;'
        'margin:4px 6px;text-align:center">{}'
        "<figcaption>{}. {} — <strong>{}</strong> {}</figcaption></figure>",
        (
            (
                grid_html(m["grid"], cell_px=9),
                n,
                m["id"],
                ratings.get(m["id"], "—"),
                LABELS.get(ratings.get(m["id"]), ""),
            )
            for n, m in enumerate(payload.get("models", []), start=1)
        ),
    )


# --------------------------------------------------------------------------- the kind


class RateKind:
    name = "rate"
    label = "Rate ten block models (1 poor … 5 excellent)"
    template = "hits/kinds/rate.html"

    def validate_config(self, config: dict[str, Any]) -> dict[str, Any]:
        return clean_config(config)

    def validate_payload(self, payload: Any, config: dict[str, Any]) -> dict[str, Any]:
        return clean_payload(payload)

    def validate_answer(
        self, answer: Any, payload: dict[str, Any], config: dict[str, Any]
    ) -> dict[str, Any]:
        return clean_answer(answer, payload)

    def render_answer(self, answer: dict[str, Any], payload: dict[str, Any]) -> str:
        if not isinstance(answer, dict):
            return escape("(no answer)")
        cells = rated_models_html(payload, answer.get("ratings") or {})
        return format_html(
            # min-width: in the admin's narrow answer column the ten drawings wrap into
            # rows of four instead of a one-per-line column
            '<div class="hit-answer hit-answer-rate" style="min-width:40em">'
            "<p><strong>{}</strong></p>{}</div>",
            payload.get("class_name", ""),
            cells,
        )

    def aggregate(
        self,
        payload: dict[str, Any],
        answers: list[dict[str, Any]],
        config: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        return aggregate_ratings(answers)

    def gold_match(
        self,
        answer: dict[str, Any],
        gold_answer: dict[str, Any],
        config: dict[str, Any] | None = None,
    ) -> bool:
        """Tolerant: ``gold_min_share`` of the ratings within ``gold_tolerance`` of gold."""
        config = config or {}
        gold = (gold_answer or {}).get("ratings") or {}
        given = (answer or {}).get("ratings") or {} if isinstance(answer, dict) else {}
        ids = sorted(gold)
        return ratings_match(
            [_score(given.get(i), LOW, HIGH) for i in ids],
            [gold[i] for i in ids],
            tolerance=config.get("gold_tolerance", GOLD_TOLERANCE),
            min_share=config.get("gold_min_share", GOLD_MIN_SHARE),
        )

    def rating_vector(self, answer: dict[str, Any], payload: dict[str, Any]) -> list[float]:
        """The answer's ratings in the payload's model order (dynamic overlap)."""
        ratings = (answer or {}).get("ratings") or {}
        return [float(ratings[m["id"]]) for m in payload.get("models", [])]


KIND = register(RateKind())
