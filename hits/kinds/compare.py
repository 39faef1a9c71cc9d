"""The ``compare`` HIT kind: rate a few candidate block models against one question.

Seed 000's Experiment 3 (§V-D) asks people to rate the candidates of the three imitation
methods (d, sd, vd) on a Likert scale, 1 (poor) to 5 (excellent), in two surveys: "how well
it represents its title" (*best representation*) and "how well it imitated your model"
(*best imitation*, the person's own model shown beside them as "Your model"). This kind is
that survey as a HIT, so a robot's user study can be run by the crowd (and by the people
whose models they are).

Payload ``{"class_name": str, "question": "representation" | "imitation", "reference":
[81 ints] | null, "models": [{"id": str, "grid": [81 ints]}, ...]}`` with 2 to
:data:`MAX_MODELS` candidates with distinct ids; ``reference`` (the model the candidates
imitate) is required for ``imitation`` and shown for either question when given.
Answer ``{"ratings": {model_id: 1..5}}``: every candidate rated, nothing else.
Aggregation: per candidate the mean rating (and normalised mean, count), and ``best``: the
id with the highest mean (``null`` on a tie).

Config (optional) ``{"gold_tolerance": 0..4}``: a gold HIT is passed when every rating is
within ``gold_tolerance`` (default 1) of the gold rating.
"""

from __future__ import annotations

from typing import Any

from django.utils.html import escape, format_html

from crowdplatform.core.text import text_problem
from crowdplatform.quality.spam import ratings_match
from hits.kinds import KindValidationError, register
from hits.kinds.build import MAX_CLASS_NAME, clean_grid, clean_text, grid_html, reject_unknown
from hits.kinds.rate import (
    HIGH,
    LOW,
    MAX_ID,
    _number,
    _score,
    aggregate_ratings,
    clean_scores,
    rated_models_html,
)

MAX_MODELS = 6
QUESTIONS = {
    "representation": "How well does each model represent a {class_name}?",
    "imitation": "How well does each model imitate your model?",
}
GOLD_TOLERANCE = 1


def clean_config(config: Any) -> dict[str, Any]:
    if config in (None, {}):
        return {}
    if not isinstance(config, dict):
        raise KindValidationError({"config": "must be an object"})
    reject_unknown(config, ("gold_tolerance",))
    tolerance = _number(config.get("gold_tolerance"))
    if tolerance is None or not 0 <= tolerance <= HIGH - LOW:
        raise KindValidationError(
            {"gold_tolerance": f"must be a number from 0 to {HIGH - LOW} (rating steps)"}
        )
    return {"gold_tolerance": config["gold_tolerance"]}


def clean_payload(payload: Any) -> dict[str, Any]:
    if not isinstance(payload, dict):
        raise KindValidationError(
            {"payload": "must be an object with class_name, question and models"}
        )
    reject_unknown(payload, ("class_name", "question", "reference", "models"))
    class_name = clean_text(
        payload.get("class_name"),
        field="class_name",
        max_length=MAX_CLASS_NAME,
        required=True,
        what="the class name",
    )
    question = payload.get("question")
    if question not in QUESTIONS:
        raise KindValidationError({"question": f"must be one of: {', '.join(QUESTIONS)}"})
    reference = payload.get("reference")
    if reference is None:
        if question == "imitation":
            raise KindValidationError(
                {"reference": "an imitation question needs the model the candidates imitate"}
            )
    else:
        reference = clean_grid(reference, field="reference", limit=None)
    models = payload.get("models")
    if not isinstance(models, list) or not 2 <= len(models) <= MAX_MODELS:
        raise KindValidationError({"models": f"must be a list of 2 to {MAX_MODELS} candidates"})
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
        out.append(
            {
                "id": model_id,
                "grid": clean_grid(model["grid"], field=f"models[{i}].grid", limit=None),
            }
        )
    return {"class_name": class_name, "question": question, "reference": reference, "models": out}


def clean_answer(answer: Any, payload: dict[str, Any]) -> dict[str, Any]:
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


def aggregate_comparison(answers: list[dict[str, Any]]) -> dict[str, Any]:
    out = aggregate_ratings(answers)
    means = {model_id: s["mean"] for model_id, s in out["models"].items()}
    best = None
    if means:
        top = max(means.values())
        leaders = [m for m, v in means.items() if v == top]
        best = leaders[0] if len(leaders) == 1 else None
    return {**out, "best": best}


def question_text(payload: dict[str, Any]) -> str:
    return QUESTIONS.get(payload.get("question", ""), "").format(
        class_name=payload.get("class_name", "")
    )


class CompareKind:
    name = "compare"
    label = "Compare candidate block models (1 poor … 5 excellent)"
    template = "hits/kinds/compare.html"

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
        ratings = answer.get("ratings") or {}
        reference = payload.get("reference")
        shown = (
            format_html(
                '<figure style="display:inline-block;vertical-align:top;margin:4px 6px;'
                'text-align:center">{}<figcaption>Their model</figcaption></figure>',
                grid_html(reference, cell_px=9),
            )
            if reference
            else ""
        )
        cells = rated_models_html(payload, ratings)
        return format_html(
            '<div class="hit-answer hit-answer-compare"><p><strong>{}</strong></p>{}{}</div>',
            question_text(payload),
            shown,
            cells,
        )

    def aggregate(
        self,
        payload: dict[str, Any],
        answers: list[dict[str, Any]],
        config: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        return aggregate_comparison(answers)

    def gold_match(
        self,
        answer: dict[str, Any],
        gold_answer: dict[str, Any],
        config: dict[str, Any] | None = None,
    ) -> bool:
        """Every rating within ``gold_tolerance`` (default 1) of the gold rating."""
        tolerance = float((config or {}).get("gold_tolerance", GOLD_TOLERANCE))
        gold = (gold_answer or {}).get("ratings") or {}
        given = (answer or {}).get("ratings") or {} if isinstance(answer, dict) else {}
        ids = sorted(gold)
        return bool(ids) and ratings_match(
            [_score(given.get(i), LOW, HIGH) for i in ids],
            [gold[i] for i in ids],
            tolerance=tolerance,
            min_share=1,
        )

    def rating_vector(self, answer: dict[str, Any], payload: dict[str, Any]) -> list[float]:
        """The answer's ratings in the payload's candidate order (dynamic overlap)."""
        ratings = (answer or {}).get("ratings") or {}
        return [float(ratings[m["id"]]) for m in payload.get("models", [])]

    def example_config(self) -> dict[str, Any]:
        return {}

    def example_payloads(self) -> list[dict[str, Any]]:
        def grid(cells: list[tuple[int, int, int]]) -> list[int]:
            out = [0] * 81
            for r, c, colour in cells:
                out[r * 9 + c] = colour
            return out

        yours = grid([(4, c, 3) for c in range(2, 7)] + [(3, 5, 1), (3, 6, 4)])
        models = [
            {"id": "d", "grid": grid([(4, c, 3) for c in range(3, 6)] + [(3, 5, 1)])},
            {"id": "sd", "grid": grid([(4, c, 3) for c in range(1, 7)] + [(3, 6, 1), (5, 2, 2)])},
            {"id": "vd", "grid": grid([(4, c, 3) for c in range(2, 7)] + [(3, 5, 1), (3, 6, 4)])},
        ]
        return [
            {"class_name": "snake", "question": q, "reference": yours, "models": models}
            for q in ("representation", "imitation")
        ]


KIND = register(CompareKind())
