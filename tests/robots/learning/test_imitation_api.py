"""The imitation API: infer, candidates, train, models; who may call it; bad input."""

from __future__ import annotations

import numpy as np
import pytest
from rest_framework.test import APIClient

from robots.imitation.search import difficulty, visual_distance
from robots.learning import selectors, services
from robots.learning.models import GoalModelVersion
from tests.factories import UserFactory
from tests.robots.factories import (
    FakeDemonstration,
    grid_from_rows,
    rating,
    synthetic_demos,
)

pytestmark = pytest.mark.django_db

INFER = "/api/v1/imitation/infer/"
CANDIDATES = "/api/v1/imitation/candidates/"
TRAIN = "/api/v1/imitation/train/"
MODELS = "/api/v1/imitation/models/"

TREE = grid_from_rows(
    ["..GGG..", ".GRGRG.", ".GGGGG.", "..GRG..", "...Y...", "...Y...", "..YYY.."], top=1, left=1
)


@pytest.fixture
def demos(monkeypatch):
    current = synthetic_demos(12)
    monkeypatch.setattr(selectors, "approved_demonstrations", lambda **kw: list(current))
    monkeypatch.setattr(selectors, "satisfaction_scores", dict)
    return current


@pytest.fixture
def trained(demos):
    return services.goal_model_train()


@pytest.fixture
def staff_api(db) -> APIClient:
    client = APIClient()
    client.force_login(UserFactory(username="staffer", is_staff=True))
    return client


# ------------------------------------------------------------------ infer
def test_infer_returns_named_marginals_and_the_mpe(robot_api, trained):
    response = robot_api.post(INFER, {"grid": list(TREE)}, format="json")
    assert response.status_code == 200, response.content
    body = response.json()
    assert body["model_version"] == trained.version
    assert abs(sum(body["class"].values()) - 1) < 1e-9
    assert next(iter(body["class"])) == "tree"  # most probable first
    assert body["class"]["tree"] > 0.9
    assert set(body["parts"]) == {"red", "yellow", "green", "blue"}
    for colour, marginal in body["parts"].items():
        assert abs(sum(marginal.values()) - 1) < 1e-9, colour
    assert body["mpe"]["class"] == "tree"
    assert body["mpe"]["parts"] == {
        "red": "fruit",
        "yellow": "trunk",
        "green": "leaves",
        "blue": "",
    }
    assert 0 < body["mpe"]["probability"] <= body["class"]["tree"]
    assert body["missing"] == []
    # which data the serving model learned from: approved, fully specified answers
    assert body["trained_on"]["source"] == trained.source
    assert body["trained_on"]["specified"] == "full"
    assert body["trained_on"]["training_size"] == trained.training_size


def test_infer_accepts_a_nested_9x9_grid_like_the_flat_one(robot_api, trained):
    flat = robot_api.post(INFER, {"grid": list(TREE)}, format="json").json()
    nested = [list(TREE[r * 9 : r * 9 + 9]) for r in range(9)]
    assert robot_api.post(INFER, {"grid": nested}, format="json").json() == flat


def test_infer_with_a_missing_colour_ignores_its_blocks(robot_api, trained):
    cells = list(TREE)
    moved = [0 if c == 1 else c for c in cells]  # the red fruit taken off ...
    moved[0] = moved[80] = 1  # ... and two red blocks put in the corners
    a = robot_api.post(INFER, {"grid": cells, "missing": ["red"]}, format="json").json()
    b = robot_api.post(INFER, {"grid": moved, "missing": [0, "RED"]}, format="json").json()
    assert a == b and a["missing"] == ["red"]
    observed = robot_api.post(INFER, {"grid": cells}, format="json").json()
    assert a["parts"]["red"] != observed["parts"]["red"]
    # the red part is predicted from the other colours: the tree's fruit
    assert next(iter(a["parts"]["red"])) == "fruit"
    assert a["mpe"]["parts"]["red"] == "fruit"
    unmasked = robot_api.post(INFER, {"grid": moved}, format="json").json()
    assert unmasked["parts"]["red"] != a["parts"]["red"]


@pytest.mark.parametrize(
    "grid",
    [
        list(TREE)[:80],
        [*list(TREE)[:80], 5],
        [*list(TREE)[:80], -1],
        [*list(TREE)[:80], True],
        [*list(TREE)[:80], 1.5],
        [*list(TREE)[:80], "1"],
        [[0] * 9] * 8 + [[0] * 8],
        "0" * 81,
        None,
        {"cells": list(TREE)},
    ],
)
def test_a_bad_grid_is_a_json_400_naming_grid(robot_api, trained, grid):
    for url in (INFER, CANDIDATES):
        response = robot_api.post(url, {"grid": grid}, format="json")
        assert response.status_code == 400, (url, grid)
        assert "grid" in response.json()


def test_missing_grid_and_bad_missing_colours_are_named(robot_api, trained):
    response = robot_api.post(INFER, {}, format="json")
    assert response.status_code == 400 and "grid" in response.json()
    for missing in (["purple"], [4], [True], "red", [None]):
        response = robot_api.post(INFER, {"grid": list(TREE), "missing": missing}, format="json")
        assert response.status_code == 400, missing
        assert "missing" in response.json()


def test_before_any_training_both_endpoints_answer_409(robot_api, demos):
    for url, body in ((INFER, {"grid": list(TREE)}), (CANDIDATES, {"grid": list(TREE)})):
        response = robot_api.post(url, body, format="json")
        assert response.status_code == 409
        assert "No goal model has been trained" in response.json()["detail"]
    # a failed training does not help either
    demos[:] = [d for d in demos if d.class_name == "car"]
    with pytest.raises(services.TrainingDataError):
        services.goal_model_train()
    assert robot_api.post(INFER, {"grid": list(TREE)}, format="json").status_code == 409


def test_who_may_call_the_endpoints(robot_api, staff_api, worker_client, anon_client, trained):
    body = {"grid": list(TREE)}
    for url in (INFER, CANDIDATES):
        assert robot_api.post(url, body, format="json").status_code == 200
        assert staff_api.post(url, body, format="json").status_code == 200
        assert worker_client.post(url, body, format="json").status_code == 403
        assert anon_client.post(url, body, format="json").status_code == 401
    assert worker_client.get(MODELS).status_code == 403
    assert anon_client.get(MODELS).status_code == 401
    assert worker_client.post(TRAIN, {}, format="json").status_code == 403
    assert anon_client.post(TRAIN, {}, format="json").status_code == 401
    assert GoalModelVersion.objects.count() == 1  # refused callers trained nothing


# ------------------------------------------------------------- candidates
def _demo(key, grid, class_name="tree", parts=("fruit", "trunk", "leaves", "")):
    return FakeDemonstration(key=key, grid=tuple(grid), class_name=class_name, part_names=parts)


@pytest.fixture
def tree_pool(demos, monkeypatch):
    """Three tree demonstrations with known properties, plus the other classes' data."""
    easy = grid_from_rows([".G.", "GRG", ".Y."], top=3, left=3)  # few blocks, central
    liked = grid_from_rows(
        [".GGG.", "GGRGG", ".GGG.", "..Y..", "..Y.."], top=2, left=2
    )  # middling, crowd loves it
    copy = grid_from_rows(
        ["..GGG..", ".GRGRG.", ".GGGGG.", "..GRG..", "...Y...", "...Y...", "..YYY.."],
        top=2,
        left=0,
    )  # the user's tree, shifted
    demos[:] = [d for d in demos if d.class_name != "tree"] + [
        _demo("assignment:1", easy),
        _demo("assignment:2", liked),
        _demo("assignment:3", copy),
        *[d for d in synthetic_demos(12) if d.class_name == "tree"][:6],
    ]
    ratings = {"assignment:2": rating(5.0, count=4), "assignment:1": rating(1.0, count=2)}
    monkeypatch.setattr(selectors, "satisfaction_scores", lambda: ratings)
    services.goal_model_train()
    return {"easy": easy, "liked": liked, "copy": copy, "demos": demos}


def test_candidates_are_the_argmin_of_d_sd_and_vd(robot_api, tree_pool):
    response = robot_api.post(CANDIDATES, {"grid": list(TREE), "class_name": "Tree"}, format="json")
    assert response.status_code == 200, response.content
    body = response.json()
    assert body["class_name"] == "Tree" and body["class_inferred"] is False
    trees = [d for d in tree_pool["demos"] if d.class_name == "tree"]
    assert body["pool_size"] == len(trees)
    by = {c["score"]: c for c in body["candidates"]}
    assert list(by) == ["d", "sd", "vd"]
    grids = np.array([d.grid for d in trees])
    # d: the easiest tree of the pool
    assert by["d"]["key"] == "assignment:1"
    assert by["d"]["difficulty"] == pytest.approx(difficulty(grids).min())
    # sd: the well-liked tree beats the easy but disliked one
    assert by["sd"]["key"] == "assignment:2"
    assert by["sd"]["satisfaction"] == 1.0 and by["sd"]["ratings"] == 4
    assert by["d"]["satisfaction"] == 0.0 and by["d"]["ratings"] == 2
    # vd: w_v dominates, so the shifted copy of the user's model wins
    assert by["vd"]["key"] == "assignment:3"
    assert by["vd"]["visual_distance"] == 0
    assert by["vd"]["visual_distance"] == visual_distance(grids, np.array(TREE)).min()
    for candidate in body["candidates"]:
        score = candidate["score"]
        assert candidate["scores"][score] <= min(c["scores"][score] for c in body["candidates"])
        assert candidate["class_name"] == "tree"
        assert len(candidate["grid"]) == 81
        assert candidate["difficulty_source"] == "hand_set"
    assert body["trained_on"]["specified"] == "full"


def test_unrated_candidates_count_as_neutral_satisfaction(robot_api, tree_pool, monkeypatch):
    monkeypatch.setattr(selectors, "satisfaction_scores", dict)
    body = robot_api.post(
        CANDIDATES, {"grid": list(TREE), "class_name": "tree"}, format="json"
    ).json()
    by = {c["score"]: c for c in body["candidates"]}
    assert all(c["satisfaction"] == 0.5 and c["ratings"] == 0 for c in by.values())
    # with equal satisfaction, sd ranks like d
    assert by["sd"]["key"] == by["d"]["key"]
    assert by["sd"]["scores"]["sd"] == pytest.approx(0.5 * by["d"]["difficulty"] + 0.25)


def test_candidates_infer_the_class_when_not_given(robot_api, tree_pool):
    body = robot_api.post(CANDIDATES, {"grid": list(TREE)}, format="json").json()
    inferred = robot_api.post(INFER, {"grid": list(TREE)}, format="json").json()
    assert body["class_inferred"] is True
    assert body["class_name"] == next(iter(inferred["class"])) == "tree"
    assert body["class_probability"] == pytest.approx(inferred["class"]["tree"])
    assert {c["key"] for c in body["candidates"]} == {
        "assignment:1",
        "assignment:2",
        "assignment:3",
    }


def test_candidates_of_an_unknown_class_are_a_404(robot_api, tree_pool):
    response = robot_api.post(
        CANDIDATES, {"grid": list(TREE), "class_name": "dragon"}, format="json"
    )
    assert response.status_code == 404
    assert "dragon" in response.json()["detail"]


# ------------------------------------------------------------ train/models
def test_a_robot_trains_a_new_version_which_then_serves(
    robot_api, trained, demos, django_capture_on_commit_callbacks
):
    demos[:] = demos[:70]
    with django_capture_on_commit_callbacks(execute=True):
        response = robot_api.post(TRAIN, {}, format="json")
    assert response.status_code == 202, response.content
    body = response.json()
    assert body["version"] == trained.version + 1
    assert response["Location"] == f"{MODELS}{body['version']}/"
    detail = robot_api.get(response["Location"]).json()
    assert detail["status"] == "ready" and detail["serving"] is True
    assert detail["training_size"] == 70
    served = robot_api.post(INFER, {"grid": list(TREE)}, format="json").json()
    assert served["model_version"] == body["version"]


def test_models_list_shows_versions_with_metrics_newest_first(staff_api, trained, demos):
    demos[:] = [d for d in demos if d.class_name == "fish"]
    with pytest.raises(services.TrainingDataError):
        services.goal_model_train()
    body = staff_api.get(MODELS).json()
    assert body["count"] == 2
    failed, ready = body["results"]
    assert (failed["version"], failed["status"], failed["serving"]) == (2, "failed", False)
    assert "at least 2 classes" in failed["error"]
    assert (ready["version"], ready["status"], ready["serving"]) == (1, "ready", True)
    assert ready["metrics"]["held_out"]["class"] > 0.7
    assert ready["source"] == "approved" and ready["campaign_ids"] is None
    assert "parameters" not in ready
    assert staff_api.get(f"{MODELS}99/").status_code == 404


def test_only_staff_choose_campaigns_and_they_must_be_build_campaigns(
    robot_api, staff_api, demos, django_capture_on_commit_callbacks
):
    from tests.robots.factories import build_campaign

    campaign = build_campaign()
    response = robot_api.post(TRAIN, {"campaign_ids": [campaign.pk]}, format="json")
    assert response.status_code == 400 and "campaign_ids" in response.json()
    response = staff_api.post(TRAIN, {"campaign_ids": [campaign.pk, 99999]}, format="json")
    assert response.status_code == 400
    assert "99999" in response.json()["campaign_ids"][0]
    for bad in ([], [0], ["x"], "1"):
        response = staff_api.post(TRAIN, {"campaign_ids": bad}, format="json")
        assert response.status_code == 400 and "campaign_ids" in response.json(), bad
    assert GoalModelVersion.objects.count() == 0
    with django_capture_on_commit_callbacks(execute=True):
        response = staff_api.post(TRAIN, {"campaign_ids": [campaign.pk]}, format="json")
    assert response.status_code == 202
    assert GoalModelVersion.objects.get().campaign_ids == [campaign.pk]
