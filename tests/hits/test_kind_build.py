"""The build kind: config, payload and answer validation, rendering, aggregation (no DB)."""

from __future__ import annotations

import pytest
from django.template.loader import render_to_string

from hits.kinds import HitKind, KindValidationError, get_kind, kind_choices
from hits.kinds.build import (
    N_CELLS,
    clean_answer,
    clean_config,
    clean_payload,
    colour_counts,
    grids_equal_up_to_translation,
)

FULL = {"data_source": "crowd", "instruction_variant": "concise", "specified": "full"}
PARTIAL = {"data_source": "local", "instruction_variant": "detailed", "specified": "partial"}
HOUSE = {"class_name": "house", "part_names": ["roof", "wall", "", "door"]}


def grid(**blocks: list[int]) -> list[int]:
    """A grid with the given cell indices set to each colour (red=[...], blue=[...])."""
    codes = {"red": 1, "yellow": 2, "green": 3, "blue": 4}
    cells = [0] * N_CELLS
    for colour, indices in blocks.items():
        for i in indices:
            cells[i] = codes[colour]
    return cells


def errors_of(fn, *args) -> dict:
    with pytest.raises(KindValidationError) as exc:
        fn(*args)
    return exc.value.errors


def test_registered_and_implements_the_protocol():
    kind = get_kind("build")
    assert isinstance(kind, HitKind)
    assert ("build", kind.label) in kind_choices()
    assert kind.template == "hits/kinds/build.html"


# ---------------------------------------------------------------- config and payload


def test_config_defaults_and_choices():
    assert clean_config({}) == FULL
    assert clean_config(None) == FULL
    assert clean_config(PARTIAL) == PARTIAL
    assert "data_source" in errors_of(clean_config, {"data_source": "mars"})
    assert "instruction_variant" in errors_of(clean_config, {"instruction_variant": "poetic"})
    assert "specified" in errors_of(clean_config, {"specified": "half"})
    assert "colour" in errors_of(clean_config, {"colour": "red"})


def test_full_payload_needs_part_names():
    assert clean_payload({"class_name": " House ", "part_names": HOUSE["part_names"]}, FULL) == {
        "class_name": "House",
        "part_names": ["roof", "wall", "", "door"],
    }
    assert "part_names" in errors_of(clean_payload, {"class_name": "house"}, FULL)
    assert "part_names" in errors_of(
        clean_payload, {"class_name": "house", "part_names": ["a"]}, FULL
    )
    assert "part_names" in errors_of(
        clean_payload, {"class_name": "house", "part_names": ["", "", "", ""]}, FULL
    )
    assert "part_names[2]" in errors_of(
        clean_payload, {"class_name": "house", "part_names": ["a", "b", 3, "d"]}, FULL
    )


def test_payload_class_name_required_and_partial_takes_no_names():
    assert "class_name" in errors_of(clean_payload, {"class_name": "  "}, PARTIAL)
    assert "class_name" in errors_of(clean_payload, {"class_name": "x" * 61}, PARTIAL)
    assert "payload" in errors_of(clean_payload, ["house"], PARTIAL)
    assert clean_payload({"class_name": "fish"}, PARTIAL) == {"class_name": "fish"}
    assert "part_names" in errors_of(clean_payload, HOUSE, PARTIAL)


# ---------------------------------------------------------------- answers


def test_a_full_answer_takes_the_hits_part_names_for_the_colours_used():
    cells = grid(red=[0, 1, 2], yellow=[9, 10])
    answer = {"cells": cells, "title": "  my   house ", "part_names": ["x", "y", "z", "w"]}
    cleaned = clean_answer(answer, HOUSE, FULL)
    assert cleaned == {"cells": cells, "title": "my house", "part_names": ["roof", "wall", "", ""]}
    # title optional when fully specified
    assert clean_answer({"cells": cells}, HOUSE, FULL)["title"] == ""


@pytest.mark.parametrize(
    "cells, message",
    [
        ("0" * 81, "list"),
        ([0] * 80, "81 cells"),
        ([0] * 82, "81 cells"),
        ([5] + [0] * 80, "cell 0"),
        ([-1] + [0] * 80, "cell 0"),
        ([0] * 80 + [1.0], "cell 80"),
        ([True] + [0] * 80, "cell 0"),
        ([0] * 80 + ["1"], "cell 80"),
        ([0] * 81, "at least one block"),
    ],
)
def test_bad_cells_are_refused_naming_cells(cells, message):
    errors = errors_of(clean_answer, {"cells": cells}, HOUSE, FULL)
    assert list(errors) == ["cells"]
    assert message in errors["cells"]


def test_missing_cells_and_non_object_answers():
    assert "cells" in errors_of(clean_answer, {"title": "t"}, HOUSE, FULL)
    assert "answer" in errors_of(clean_answer, [0] * 81, HOUSE, FULL)
    assert "answer" in errors_of(clean_answer, None, HOUSE, FULL)
    assert "colour" in errors_of(clean_answer, {"cells": grid(red=[0]), "colour": 1}, HOUSE, FULL)


def test_at_most_fifteen_blocks_per_colour():
    ok = grid(red=list(range(15)), blue=list(range(20, 35)))
    assert colour_counts(clean_answer({"cells": ok}, HOUSE, FULL)["cells"]) == (15, 0, 0, 15)
    errors = errors_of(clean_answer, {"cells": grid(red=list(range(16)))}, HOUSE, FULL)
    assert errors == {"cells": "at most 15 red blocks (got 16)"}
    errors = errors_of(clean_answer, {"cells": grid(blue=list(range(40, 57)))}, HOUSE, FULL)
    assert errors == {"cells": "at most 15 blue blocks (got 17)"}


def test_full_answer_may_not_use_a_colour_without_a_part():
    # HOUSE gives no green part
    errors = errors_of(clean_answer, {"cells": grid(red=[0], green=[5])}, HOUSE, FULL)
    assert "green" in errors["cells"]


def test_partial_answer_needs_a_title_and_a_name_per_used_colour():
    payload = {"class_name": "fish"}
    cells = grid(red=[40, 41], blue=[42])
    answer = {"cells": cells, "title": "Nemo", "part_names": ["body", "", "ignored", " fin "]}
    assert clean_answer(answer, payload, PARTIAL) == {
        "cells": cells,
        "title": "Nemo",
        "part_names": ["body", "", "", "fin"],
    }
    errors = errors_of(
        clean_answer, {**answer, "part_names": ["body", "", "", " "]}, payload, PARTIAL
    )
    assert list(errors) == ["part_names[3]"] and "blue" in errors["part_names[3]"]
    errors = errors_of(clean_answer, {"cells": cells, "title": "Nemo"}, payload, PARTIAL)
    assert list(errors) == ["part_names[0]"]
    assert "title" in errors_of(clean_answer, {**answer, "title": " "}, payload, PARTIAL)
    assert "title" in errors_of(clean_answer, {**answer, "title": "t" * 81}, payload, PARTIAL)
    assert "title" in errors_of(clean_answer, {**answer, "title": 7}, payload, PARTIAL)
    assert "part_names" in errors_of(
        clean_answer, {**answer, "part_names": ["a"]}, payload, PARTIAL
    )
    assert "part_names[0]" in errors_of(
        clean_answer, {**answer, "part_names": ["x" * 41, "", "", "fin"]}, payload, PARTIAL
    )


def test_the_kind_validates_with_its_campaign_config():
    kind = get_kind("build")
    config = kind.validate_config({"specified": "partial"})
    payload = kind.validate_payload({"class_name": "snake"}, config)
    with pytest.raises(KindValidationError) as exc:
        kind.validate_answer({"cells": grid(green=[1, 2, 3]), "title": "s"}, payload, config)
    assert "part_names[2]" in exc.value.errors


# ---------------------------------------------------------------- rendering and aggregation


def test_render_answer_draws_the_grid_and_escapes_text():
    kind = get_kind("build")
    answer = {
        "cells": grid(red=[0, 1], blue=[80]),
        "title": "<script>alert(1)</script>",
        "part_names": ["<b>roof</b>", "", "", "door"],
    }
    html = kind.render_answer(answer, {"class_name": "house & <i>home</i>"})
    assert "<script>" not in html and "&lt;script&gt;" in html
    assert "<b>roof</b>" not in html and "&lt;b&gt;roof&lt;/b&gt;" in html
    assert "house &amp; &lt;i&gt;home&lt;/i&gt;" in html
    assert html.count("<td ") == 81
    assert html.count('title="red"') == 2 and html.count('title="blue"') == 1
    assert html.count('title="empty"') == 78
    assert "2 red, 1 blue" in html


def test_aggregate_lists_every_approved_model():
    a = {"cells": grid(red=[0]), "title": "a", "part_names": ["x", "", "", ""]}
    b = {"cells": grid(red=[1]), "title": "b", "part_names": ["x", "", "", ""]}
    result = get_kind("build").aggregate(HOUSE, [a, b, a])
    assert result["count"] == 3 and result["distinct"] == 2
    assert result["keys"][0] == result["keys"][2] != result["keys"][1]
    assert [m["title"] for m in result["models"]] == ["a", "b", "a"]


def test_gold_match_ignores_where_the_model_sits():
    a = grid(red=[0, 1], blue=[9])
    shifted = grid(red=[40, 41], blue=[49])
    other = grid(red=[40, 41], blue=[50])
    assert grids_equal_up_to_translation(a, shifted)
    assert not grids_equal_up_to_translation(a, other)
    assert get_kind("build").gold_match({"cells": a}, {"cells": shifted})


# ---------------------------------------------------------------- the template


def _render(payload, config, preview=False):
    return render_to_string(
        "hits/kinds/build.html",
        {"payload": payload, "config": config, "preview": preview, "hit": None, "assignment": None},
    )


def test_template_full_shows_what_to_build_and_the_part_names():
    html = _render(HOUSE, FULL)
    assert "Build a HOUSE" in html
    assert html.count('class="build-cell"') == 81
    for part in ("roof", "wall", "door"):
        assert part in html
    assert 'name="part_names' not in html  # nothing to type when fully specified
    assert 'data-preview="0"' in html
    assert "build.js" in html and "kinds.css" in html


def test_template_partial_has_name_inputs_and_a_title_and_variants_differ():
    partial = _render({"class_name": "fish"}, PARTIAL)
    assert "Build a FISH" in partial
    assert partial.count('class="part-input"') == 4
    assert 'id="build-title"' in partial and 'aria-required="true"' in partial
    concise = _render({"class_name": "fish"}, {**PARTIAL, "instruction_variant": "concise"})
    assert "robot will learn" in partial and "robot will learn" not in concise


def test_template_preview_disables_inputs_and_escapes_the_class():
    html = _render({"class_name": "<img src=x>"}, PARTIAL, preview=True)
    assert "<img src=x>" not in html
    assert 'data-preview="1"' in html
    assert html.count("disabled") >= 81 + 4 + 1


def test_template_shows_a_submitted_answer_read_only():
    class Done:
        pk = 3
        answer = {"cells": grid(red=[0]), "title": "</script><b>x", "part_names": ["", "", "", ""]}

    html = render_to_string(
        "hits/kinds/build.html",
        {"payload": HOUSE, "config": FULL, "preview": True, "assignment": Done()},
    )
    assert 'id="build-saved"' in html and "</script><b>" not in html
    assert 'data-draft="hits-draft-3"' in html
