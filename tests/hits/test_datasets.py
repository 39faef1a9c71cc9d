"""hits.datasets: the demonstration dataset and crowd-satisfaction scores from approved work."""

from __future__ import annotations

import csv
import io
import json

import pytest

from hits.datasets import (
    CSV_COLUMNS,
    Demonstration,
    Satisfaction,
    demonstrations,
    demonstrations_csv,
    demonstrations_json,
    satisfaction_scores,
)
from hits.kinds import get_kind
from tests.hits.factories_kinds import (
    AssignmentFactory,
    CampaignFactory,
    HITFactory,
    cells_with,
    rate_hit,
)

pytestmark = pytest.mark.django_db

build = get_kind("build")
rate = get_kind("rate")


def submitted_build(hit, **kwargs):
    """An assignment whose answer went through the kind's validation, as on submit."""
    answer = build.validate_answer(kwargs.pop("answer"), hit.payload, hit.campaign.config)
    return AssignmentFactory(hit=hit, answer=answer, **kwargs)


def test_approved_build_answers_become_demonstrations():
    hit = HITFactory()
    a = submitted_build(
        hit,
        answer={"cells": cells_with(red=[0, 1], yellow=[9, 10, 11]), "title": "Home"},
    )
    demos = demonstrations()
    assert demos == [
        Demonstration(
            key=f"assignment:{a.pk}",
            grid=tuple(cells_with(red=[0, 1], yellow=[9, 10, 11])),
            class_name="house",
            part_names=("roof", "wall", "", ""),  # "door" given but blue unused
            source="crowd",
            worker_id=a.worker_id,
            campaign_id=hit.campaign_id,
            title="Home",
        )
    ]
    assert len(demos[0].grid) == 81 and all(isinstance(c, int) for c in demos[0].grid)


def test_only_approved_work_of_build_campaigns_counts():
    hit = HITFactory()
    kept = submitted_build(hit, answer={"cells": cells_with(red=[0])})
    for status in ("submitted", "rejected"):
        submitted_build(hit, answer={"cells": cells_with(red=[1])}, status=status)
    AssignmentFactory(hit=hit, status="accepted", answer=None, submitted_at=None)
    AssignmentFactory(hit=hit, status="returned", answer=None, submitted_at=None)
    rating = rate_hit({"assignment:1": cells_with(red=[0])})
    AssignmentFactory(hit=rating, answer={"ratings": {"assignment:1": 4}})
    assert [d.key for d in demonstrations()] == [f"assignment:{kept.pk}"]


def test_partial_campaigns_carry_the_workers_names_normalised_and_the_source():
    campaign = CampaignFactory(
        config={"data_source": "local", "instruction_variant": "detailed", "specified": "partial"}
    )
    hit = HITFactory(campaign=campaign, payload={"class_name": "Fish"})
    answer = {
        "cells": cells_with(green=[40, 41], blue=[42]),
        "title": "Nemo",
        "part_names": ["", "", "  Big  Body ", "Tail"],
    }
    submitted_build(hit, answer=answer)
    (demo,) = demonstrations()
    assert demo.class_name == "fish"
    assert demo.part_names == ("", "", "big body", "tail")
    assert demo.source == "local"
    assert demo.title == "Nemo"


def test_campaign_filter_and_order():
    first, second = CampaignFactory(), CampaignFactory()
    a1 = submitted_build(HITFactory(campaign=first), answer={"cells": cells_with(red=[0])})
    a2 = submitted_build(HITFactory(campaign=second), answer={"cells": cells_with(red=[1])})
    a3 = submitted_build(HITFactory(campaign=first), answer={"cells": cells_with(red=[2])})
    assert [d.key for d in demonstrations()] == [f"assignment:{a.pk}" for a in (a1, a2, a3)]
    assert [d.key for d in demonstrations(campaign_ids=[first.pk])] == [
        f"assignment:{a1.pk}",
        f"assignment:{a3.pk}",
    ]
    assert demonstrations(campaign_ids=[]) == []


def test_an_unusable_stored_answer_is_skipped_not_fatal(caplog):
    hit = HITFactory()
    good = submitted_build(hit, answer={"cells": cells_with(red=[0])})
    bad = AssignmentFactory(hit=hit, answer={"cells": [9] * 81})
    assert [d.key for d in demonstrations()] == [f"assignment:{good.pk}"]
    assert f"assignment {bad.pk}" in caplog.text


def test_satisfaction_pools_approved_ratings_per_model():
    demo_hit = HITFactory()
    d1 = submitted_build(demo_hit, answer={"cells": cells_with(red=[0, 1])})
    d2 = submitted_build(demo_hit, answer={"cells": cells_with(red=[5])})
    keys = [d.key for d in demonstrations()]
    assert keys == [f"assignment:{d1.pk}", f"assignment:{d2.pk}"]
    models = {d.key: list(d.grid) for d in demonstrations()}
    campaign = CampaignFactory(kind="rate", config={})
    hit = rate_hit(models, campaign=campaign)
    other = rate_hit({keys[0]: models[keys[0]]})  # another campaign rates model 1 again
    for ratings in ({keys[0]: 5, keys[1]: 2}, {keys[0]: 4, keys[1]: 1}):
        answer = rate.validate_answer({"ratings": ratings}, hit.payload, {})
        AssignmentFactory(hit=hit, answer=answer)
    AssignmentFactory(hit=hit, answer={"ratings": {keys[0]: 1, keys[1]: 1}}, status="rejected")
    AssignmentFactory(hit=hit, answer={"ratings": {keys[0]: 1, keys[1]: 1}}, status="submitted")
    AssignmentFactory(hit=other, answer={"ratings": {keys[0]: 3}})

    scores = satisfaction_scores()
    assert scores[keys[0]] == Satisfaction(mean=4.0, normalised=0.75, count=3)
    assert scores[keys[1]] == Satisfaction(mean=1.5, normalised=0.125, count=2)
    only = satisfaction_scores(campaign_ids=[campaign.pk])
    assert only[keys[0]] == Satisfaction(mean=4.5, normalised=0.875, count=2)
    assert satisfaction_scores(campaign_ids=[other.campaign_id]) == {
        keys[0]: Satisfaction(mean=3.0, normalised=0.5, count=1)
    }


def test_build_answers_are_not_read_as_ratings():
    submitted_build(HITFactory(), answer={"cells": cells_with(red=[0])})
    assert satisfaction_scores() == {}


# ---------------------------------------------------------------- exports


def _demos():
    hit = HITFactory(payload={"class_name": "=HYPERLINK(1)", "part_names": ["+roof", "", "", ""]})
    submitted_build(hit, answer={"cells": cells_with(red=[0, 80]), "title": "@home, sweet"})
    local = CampaignFactory(
        config={"data_source": "local", "instruction_variant": "concise", "specified": "partial"}
    )
    submitted_build(
        HITFactory(campaign=local, payload={"class_name": "snake"}),
        answer={
            "cells": cells_with(green=[1, 2, 3]),
            "title": 'a "long" one',
            "part_names": ["", "", "body", ""],
        },
    )
    return demonstrations()


def test_csv_export_one_row_per_demonstration_safe_for_spreadsheets():
    demos = _demos()
    rows = list(csv.DictReader(io.StringIO(demonstrations_csv(demos))))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) == 2
    first, second = rows
    assert first["class_name"] == "'=hyperlink(1)"  # never a formula
    assert first["part_red"] == "'+roof" and first["title"] == "'@home, sweet"
    assert first["grid"] == "1" + "0" * 79 + "1"
    assert second["class_name"] == "snake" and second["part_green"] == "body"
    assert second["source"] == "local" and second["title"] == 'a "long" one'
    assert second["worker_id"] == str(demos[1].worker_id)
    assert [int(c) for c in second["grid"]] == list(demos[1].grid)


def test_json_export_round_trips():
    demos = _demos()
    data = json.loads(demonstrations_json(demos))
    assert [
        Demonstration(**{**row, "grid": tuple(row["grid"]), "part_names": tuple(row["part_names"])})
        for row in data
    ] == demos
    assert data[1]["grid"][1:4] == [3, 3, 3]
    assert demonstrations_json([]) == "[]"
    assert demonstrations_csv([]).strip() == ",".join(CSV_COLUMNS)
