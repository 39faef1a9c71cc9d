"""The rate kind: payload and answer validation, aggregation, rendering (no DB)."""

from __future__ import annotations

import pytest
from django.template.loader import render_to_string

from hits.kinds import HitKind, KindValidationError, get_kind
from hits.kinds.rate import aggregate_ratings, clean_answer, clean_config, clean_payload


def model_grid(n: int) -> list[int]:
    """A distinct small model per n: n red blocks from the corner, one blue block."""
    cells = [0] * 81
    for i in range(n):
        cells[i] = 1
    cells[80] = 4
    return cells


def payload(n: int = 10) -> dict:
    return {
        "class_name": "turtle",
        "models": [{"id": f"assignment:{i}", "grid": model_grid(i)} for i in range(1, n + 1)],
    }


def all_rated(p: dict, value=3) -> dict:
    return {"ratings": {m["id"]: value for m in p["models"]}}


def errors_of(fn, *args) -> dict:
    with pytest.raises(KindValidationError) as exc:
        fn(*args)
    return exc.value.errors


def test_registered_with_the_protocol():
    kind = get_kind("rate")
    assert isinstance(kind, HitKind)
    assert kind.template == "hits/kinds/rate.html"
    assert kind.validate_config({}) == {}
    assert "stars" in errors_of(clean_config, {"stars": 7})


def test_payload_of_ten_models():
    p = payload()
    assert clean_payload(p) == p
    assert "models" in errors_of(clean_payload, payload(11))
    assert "models" in errors_of(clean_payload, {"class_name": "turtle", "models": []})
    assert "class_name" in errors_of(clean_payload, {**payload(), "class_name": ""})
    assert "colour" in errors_of(clean_payload, {**payload(), "colour": "red"})


def test_payload_models_need_unique_ids_and_valid_grids():
    p = payload(3)
    p["models"][2]["id"] = p["models"][0]["id"]
    assert "duplicate" in errors_of(clean_payload, p)["models[2].id"]
    p = payload(3)
    p["models"][1]["grid"] = [0] * 80
    assert "models[1].grid" in errors_of(clean_payload, p)
    p = payload(3)
    p["models"][1]["grid"] = [0] * 81
    assert "at least one block" in errors_of(clean_payload, p)["models[1].grid"]
    p = payload(3)
    p["models"][0] = {"id": "x"}
    assert "models[0]" in errors_of(clean_payload, p)
    p = payload(3)
    p["models"][0]["id"] = 17
    assert "models[0].id" in errors_of(clean_payload, p)


def test_every_model_rated_1_to_5_nothing_extra():
    p = payload()
    answer = all_rated(p)
    answer["ratings"]["assignment:4"] = 5
    answer["ratings"]["assignment:5"] = "1"  # a form value: accepted as the integer
    cleaned = clean_answer(answer, p)
    assert cleaned["ratings"]["assignment:4"] == 5
    assert cleaned["ratings"]["assignment:5"] == 1
    assert len(cleaned["ratings"]) == 10

    missing = all_rated(p)
    del missing["ratings"]["assignment:7"]
    assert errors_of(clean_answer, missing, p) == {"ratings[assignment:7]": "rate model 7 (1..5)"}

    extra = all_rated(p)
    extra["ratings"]["assignment:99"] = 3
    assert "ratings[assignment:99]" in errors_of(clean_answer, extra, p)

    for bad in (0, 6, 2.5, True, None, "five", [3]):
        wrong = all_rated(p)
        wrong["ratings"]["assignment:2"] = bad
        assert "ratings[assignment:2]" in errors_of(clean_answer, wrong, p), bad

    assert "ratings" in errors_of(clean_answer, {"ratings": [3] * 10}, p)
    assert "ratings" in errors_of(clean_answer, {}, p)
    assert "answer" in errors_of(clean_answer, "3333333333", p)
    assert "comment" in errors_of(clean_answer, {**all_rated(p), "comment": "hi"}, p)


def test_aggregate_mean_normalised_count():
    p = payload(2)
    a, b = "assignment:1", "assignment:2"
    answers = [
        {"ratings": {a: 5, b: 1}},
        {"ratings": {a: 4, b: 1}},
        {"ratings": {a: 3, b: 2}},
    ]
    result = get_kind("rate").aggregate(p, answers)["models"]
    assert result[a] == {"mean": 4.0, "normalised": 0.75, "count": 3}
    assert result[b]["mean"] == pytest.approx(4 / 3)
    assert result[b]["normalised"] == pytest.approx((4 / 3 - 1) / 4)
    assert aggregate_ratings([]) == {"models": {}}
    top = aggregate_ratings([{"ratings": {a: 5}}])["models"][a]
    low = aggregate_ratings([{"ratings": {a: 1}}])["models"][a]
    assert (top["normalised"], low["normalised"]) == (1.0, 0.0)


def test_render_answer_shows_each_model_with_its_rating_escaped():
    p = payload(3)
    p["class_name"] = "<b>turtle</b>"
    p["models"][0]["id"] = "<script>x</script>"
    answer = {"ratings": {"<script>x</script>": 5, "assignment:2": 2, "assignment:3": 4}}
    html = get_kind("rate").render_answer(answer, p)
    assert "<script>" not in html and "&lt;script&gt;" in html
    assert "&lt;b&gt;turtle" in html
    assert html.count("<table") == 3 and html.count("<td ") == 243
    assert "<strong>5</strong> excellent" in html and "<strong>2</strong> fair" in html


def test_template_draws_a_star_group_per_model():
    p = payload()
    html = render_to_string("hits/kinds/rate.html", {"payload": p, "preview": False})
    assert "Rate these models of a TURTLE" in html
    assert html.count('type="radio"') == 50
    assert html.count("<legend>Model ") == 10
    assert 'id="rate-models"' in html and "rate.js" in html
    assert "5 (excellent) for model 10" in html
    preview = render_to_string("hits/kinds/rate.html", {"payload": p, "preview": True})
    assert preview.count("disabled") == 50 and 'data-preview="1"' in preview
