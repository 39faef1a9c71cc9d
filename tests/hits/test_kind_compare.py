"""The compare kind (seed 000's Experiment 3 as a HIT): validation, aggregation, gold, page."""

from __future__ import annotations

import pytest
from django.template.loader import render_to_string

from hits.kinds import HitKind, KindValidationError, get_kind
from hits.kinds.compare import aggregate_comparison, clean_answer, clean_config, clean_payload


def grid(n: int) -> list[int]:
    cells = [0] * 81
    for i in range(n):
        cells[9 * 4 + i] = 3
    return cells


def payload(question: str = "imitation", n: int = 3) -> dict:
    return {
        "class_name": "snake",
        "question": question,
        "reference": grid(5),
        "models": [
            {"id": m, "grid": grid(2 + i)}
            for i, m in enumerate(["d", "sd", "vd", "x", "y", "z"][:n])
        ],
    }


def errors_of(fn, *args) -> dict:
    with pytest.raises(KindValidationError) as exc:
        fn(*args)
    return exc.value.errors


def test_registered_and_its_examples_are_valid():
    kind = get_kind("compare")
    assert isinstance(kind, HitKind)
    assert [clean_payload(p) for p in kind.example_payloads()] == kind.example_payloads()
    assert clean_config({}) == {}
    assert "gold_tolerance" in errors_of(clean_config, {"gold_tolerance": 9})
    assert "stars" in errors_of(clean_config, {"stars": 1})


def test_payload_rules_name_the_field():
    assert clean_payload(payload()) == payload()
    assert "question" in errors_of(clean_payload, {**payload(), "question": "beauty"})
    assert "reference" in errors_of(clean_payload, {**payload(), "reference": None})
    # a representation question may leave the reference out
    assert clean_payload({**payload("representation"), "reference": None})["reference"] is None
    assert "models" in errors_of(clean_payload, payload(n=1))
    p = payload()
    p["models"][1]["id"] = "d"
    assert "duplicate" in errors_of(clean_payload, p)["models[1].id"]
    p = payload()
    p["models"][0]["id"] = "bad\x00id"
    assert "models[0].id" in errors_of(clean_payload, p)
    assert "reference" in errors_of(clean_payload, {**payload(), "reference": [9] * 81})


def test_every_candidate_rated_1_to_5():
    p = payload()
    assert clean_answer({"ratings": {"d": 1, "sd": 4, "vd": "5"}}, p) == {
        "ratings": {"d": 1, "sd": 4, "vd": 5}
    }
    assert "ratings[vd]" in errors_of(clean_answer, {"ratings": {"d": 1, "sd": 4}}, p)
    assert "ratings[sd]" in errors_of(clean_answer, {"ratings": {"d": 1, "sd": 6, "vd": 2}}, p)
    assert "ratings[q]" in errors_of(
        clean_answer, {"ratings": {"d": 1, "sd": 2, "vd": 2, "q": 3}}, p
    )


def test_the_best_candidate_is_the_highest_mean_and_a_tie_has_none():
    answers = [{"ratings": {"d": 1, "sd": 3, "vd": 5}}, {"ratings": {"d": 2, "sd": 4, "vd": 4}}]
    out = aggregate_comparison(answers)
    assert out["best"] == "vd"
    assert out["models"]["sd"]["mean"] == 3.5
    tie = aggregate_comparison([{"ratings": {"d": 2, "sd": 4, "vd": 4}}])
    assert tie["best"] is None


def test_gold_is_tolerant_by_one_step():
    kind = get_kind("compare")
    gold = {"ratings": {"d": 1, "sd": 3, "vd": 5}}
    assert kind.gold_match({"ratings": {"d": 2, "sd": 3, "vd": 4}}, gold, {})
    assert not kind.gold_match({"ratings": {"d": 3, "sd": 3, "vd": 5}}, gold, {})
    assert kind.gold_match({"ratings": {"d": 3, "sd": 3, "vd": 5}}, gold, {"gold_tolerance": 2})


def test_the_page_shows_the_question_your_model_and_every_candidate():
    p = payload()
    html = render_to_string(
        "hits/kinds/compare.html", {"payload": p, "preview": False, "assignment": None}
    )
    assert "imitates your model best" in html
    assert 'id="compare-reference"' in html and "Your model" in html
    assert html.count('class="rate-model"') == 3
    review = get_kind("compare").render_answer({"ratings": {"d": 1, "sd": 3, "vd": 5}}, p)
    assert "Their model" in review and "<strong>5</strong>" in review
