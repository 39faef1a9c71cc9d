"""Spam signals: wrong gold answers, identical answers across accounts, blank work."""

from __future__ import annotations

from fractions import Fraction

import pytest

from crowdplatform.quality.spam import (
    GoldScore,
    answer_digest,
    canonical_answer,
    duplicate_submissions,
    gold_error_rate,
    is_blank,
    is_spammer,
    score_gold,
)


def test_gold_score_counts_only_gold_items() -> None:
    gold = {"g1": "cup", "g2": {"x": 1, "y": 2}, "g3": frozenset({"mug", "cup"})}
    answers = {"g1": "cup", "g2": {"y": 2, "x": 1}, "g3": "mug", "other": "whatever"}
    assert score_gold(answers, gold) == GoldScore(correct=3, total=3)
    wrong = {"g1": "bowl", "g2": {"x": 1, "y": 3}, "g3": "plate"}
    score = score_gold(wrong, gold)
    assert score == GoldScore(0, 3)
    assert score.errors == 3 and score.error_rate == 1.0
    assert score_gold({"other": 1}, gold) == GoldScore(0, 0)


def test_gold_error_rate() -> None:
    assert gold_error_rate(3, 4) == 0.25
    assert gold_error_rate(0, 0) == 0.0
    with pytest.raises(ValueError):
        gold_error_rate(5, 4)
    with pytest.raises(ValueError):
        gold_error_rate(-1, 4)


def test_a_single_wrong_gold_answer_is_a_slip_not_spam() -> None:
    assert not is_spammer(0, 1)
    assert not is_spammer(1, 2)
    assert not is_spammer(2, 3)


def test_repeated_wrong_gold_answers_make_a_spammer() -> None:
    assert is_spammer(1, 3)  # 2 of 3 wrong
    assert is_spammer(0, 3)
    assert is_spammer(4, 10)  # 60 % wrong


def test_spam_threshold_is_strict_and_exact() -> None:
    assert not is_spammer(5, 10, max_error_rate=0.5)  # exactly 50 %: tolerated
    assert is_spammer(4, 10, max_error_rate=0.5)
    assert not is_spammer(7, 10, max_error_rate=0.3)  # 3/10 is not above 0.3
    assert is_spammer(7, 10, max_error_rate=Fraction(29, 100))
    assert not is_spammer(0, 4, min_gold=5)
    assert is_spammer(1, 10, max_error_rate=0.0) and not is_spammer(10, 10, max_error_rate=0.0)


def test_spam_parameters_are_validated() -> None:
    with pytest.raises(ValueError):
        is_spammer(1, 3, min_gold=0)
    with pytest.raises(ValueError):
        is_spammer(1, 3, max_error_rate=1.5)
    with pytest.raises(TypeError):
        is_spammer(1.0, 3)  # type: ignore[arg-type]


def test_canonical_answer_ignores_key_order_whitespace_and_number_spelling() -> None:
    a = {"cells": [0, 1, 2], "title": "house", "parts": {"red": "roof", "blue": "door"}}
    b = {"parts": {"blue": "door", "red": "roof"}, "title": "house", "cells": (0, 1.0, 2)}
    assert canonical_answer(a) == canonical_answer(b)
    assert answer_digest(a) == answer_digest(b)
    assert len(answer_digest(a)) == 64
    assert canonical_answer({"s": {3, 1, 2}}) == '{"s":[1,2,3]}'
    assert canonical_answer("Läufer") == '"Läufer"'
    assert answer_digest({"a": 1}) != answer_digest({"a": 2})
    with pytest.raises(ValueError):
        canonical_answer({"x": float("nan")})
    with pytest.raises(TypeError):
        canonical_answer({"x": object()})


def test_identical_answers_from_several_accounts_are_found() -> None:
    copied = {"polygons": [[[1, 2], [5, 2], [5, 9]]], "names": ["mug"]}
    submissions = [
        ("acct-1", copied),
        ("acct-2", {"names": ["mug"], "polygons": [[[1, 2], [5, 2], [5, 9]]]}),
        ("acct-3", copied),
        ("honest", {"polygons": [[[1, 2], [6, 2], [5, 9]]], "names": ["mug"]}),
        ("repeater", {"names": ["cup"], "polygons": []}),
        ("repeater", {"names": ["cup"], "polygons": []}),
    ]
    found = duplicate_submissions(submissions)
    assert found == {answer_digest(copied): frozenset({"acct-1", "acct-2", "acct-3"})}
    assert duplicate_submissions(submissions, min_workers=4) == {}


def test_blank_answers_are_not_reported_as_duplicates_by_default() -> None:
    blank = {"cells": [0] * 81, "title": ""}
    subs = [("a", blank), ("b", blank)]
    assert duplicate_submissions(subs) == {}
    assert duplicate_submissions(subs, skip_blank=False) == {
        answer_digest(blank): frozenset({"a", "b"})
    }
    with pytest.raises(ValueError):
        duplicate_submissions(subs, min_workers=1)


@pytest.mark.parametrize(
    "answer",
    [
        None,
        "",
        "   \n",
        [],
        {},
        0,
        0.0,
        False,
        {"cells": [0] * 81, "title": "", "parts": {"red": "", "blue": " "}},
        {"polygons": [], "names": [], "all_done": False},
        {"ratings": [None] * 10},
    ],
)
def test_no_work_at_all_is_blank(answer: object) -> None:
    assert is_blank(answer)


@pytest.mark.parametrize(
    "answer",
    [
        "x",
        1,
        True,
        {"cells": [0] * 80 + [3], "title": ""},
        {"cells": [0] * 81, "title": "tower"},
        {"polygons": [], "names": [], "all_done": True},
        {"ratings": [None] * 9 + [4]},
    ],
)
def test_any_work_is_not_blank(answer: object) -> None:
    assert not is_blank(answer)


def test_metadata_keys_can_be_ignored() -> None:
    answer = {"cells": [0] * 81, "client": {"ua": "Firefox", "ms": 5231}}
    assert not is_blank(answer)
    assert is_blank(answer, ignore_keys={"client"})
