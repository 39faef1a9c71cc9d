"""A tiny HIT kind used only by the HIT machinery's tests: a yes/no question.

payload ``{"question": str}``; config ``{"strict": bool}`` (optional); answer
``{"value": "yes" | "no", "comment": str (optional)}``.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

from django.utils.html import format_html

from hits.kinds import KindValidationError, get_kind, kind_choices, register


class YesNoKind:
    name = "yesno"
    label = "Yes or no (test kind)"
    template = "hits_test/yesno.html"

    def validate_config(self, config: dict[str, Any]) -> dict[str, Any]:
        unknown = set(config) - {"strict"}
        if unknown:
            raise KindValidationError({sorted(unknown)[0]: "unknown setting"})
        if "strict" in config and not isinstance(config["strict"], bool):
            raise KindValidationError({"strict": "must be true or false"})
        return {"strict": bool(config.get("strict", False))}

    def validate_payload(self, payload: Any, config: dict[str, Any]) -> dict[str, Any]:
        if not isinstance(payload, dict):
            raise KindValidationError({"payload": "must be an object"})
        question = payload.get("question")
        if not isinstance(question, str) or not question.strip():
            raise KindValidationError({"question": "a non-empty question is required"})
        return {"question": question.strip()}

    def validate_answer(self, answer: Any, payload: dict[str, Any], config: dict[str, Any]):
        if not isinstance(answer, dict):
            raise KindValidationError({"answer": "must be an object"})
        if answer.get("value") not in ("yes", "no"):
            raise KindValidationError({"value": "answer yes or no"})
        comment = answer.get("comment", "")
        if not isinstance(comment, str):
            raise KindValidationError({"comment": "must be text"})
        return {"value": answer["value"], "comment": comment}

    def render_answer(self, answer: dict[str, Any], payload: dict[str, Any]) -> str:
        return format_html('<strong class="yesno-answer">{}</strong>', answer.get("value"))

    def aggregate(
        self,
        payload: dict[str, Any],
        answers: list[dict[str, Any]],
        config: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        counts = Counter(a["value"] for a in answers)
        majority = counts.most_common(1)[0][0] if counts else None
        return {"yes": counts["yes"], "no": counts["no"], "majority": majority}


def ensure_registered() -> YesNoKind:
    kind_choices()  # load the built-in kinds first (the registry only does so while empty)
    try:
        return get_kind("yesno")  # type: ignore[return-value]
    except KindValidationError:
        return register(YesNoKind())  # type: ignore[return-value]


YESNO = ensure_registered()
