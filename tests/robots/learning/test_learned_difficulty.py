"""The robot's learned difficulty (seed 000's future work): fitted on its stored build
outcomes, compared with the hand-set d on held-out builds, used by the d candidate only
when it wins."""

from __future__ import annotations

import numpy as np
import pytest

from robots.imitation.search import difficulty as hand_set_d
from robots.jobs.models import RobotJob
from robots.jobs.services import job_claim, job_create, job_finish
from robots.learning import services
from robots.learning.difficulty import (
    MIN_BUILDS,
    build_outcomes,
    difficulty_model_fit,
    learned_difficulty_for,
)
from robots.learning.models import GoalModelVersion
from robots.sim.difficulty import LearnedDifficulty, grid_features

pytestmark = pytest.mark.django_db


def _blob(top: int, left: int, colour: int = 3) -> list[int]:
    """A compact 3 x 3 block near the centre: many abutting pairs, low hand-set d."""
    g = [0] * 81
    for r in range(top, top + 3):
        for c in range(left, left + 3):
            g[r * 9 + c] = colour
    return g


def _cross(row: int, col: int, colour: int = 3) -> list[int]:
    """Nine blocks in an X around (row, col): no two abut, spread wider than a blob (the
    hand-set d calls it harder)."""
    g = [0] * 81
    for dr, dc in [(0, 0), (-1, -1), (-1, 1), (1, -1), (1, 1), (-2, -2), (-2, 2), (2, -2), (2, 2)]:
        g[(row + dr) * 9 + col + dc] = colour
    return g


def _finished(robot, grid, *, success: bool, n: int) -> None:
    job, _ = job_create(client=robot, kind="build_model", key=f"b{n}", payload={"grid": grid})
    job_claim(client=robot, claim_id=f"c{n}", job_ids=[job.pk])
    job_finish(
        client=robot,
        job_id=job.pk,
        claim_id=f"c{n}",
        status="done",
        outcome={"success": success, "n_blocks": 9},
    )


@pytest.fixture
def robot_builds(robot):
    """Blobs fail (their blocks knock each other), crosses succeed, though the hand-set d
    ranks the blobs as the easier ones."""
    client = robot[0]
    n = 0
    for top in range(1, 6):
        for left in range(1, 6):
            _finished(client, _blob(top, left), success=False, n=n)
            _finished(client, _cross(top + 1, left + 1), success=True, n=n + 1)
            n += 2
    return client


def test_outcomes_are_read_from_the_robots_finished_build_jobs(robot_builds, other_robot_api):
    grids, failed = build_outcomes(client=robot_builds)
    assert grids.shape == (50, 81) and failed.tolist() == [1, 0] * 25
    # a job without a grid or without a success flag says nothing about difficulty
    job, _ = job_create(client=robot_builds, kind="build_model", key="odd", payload={})
    job_claim(client=robot_builds, claim_id="odd", job_ids=[job.pk])
    job_finish(client=robot_builds, job_id=job.pk, claim_id="odd", status="failed", outcome={})
    assert build_outcomes(client=robot_builds)[0].shape[0] == 50


def test_the_learned_difficulty_wins_when_it_predicts_held_out_failures_better(robot_builds):
    grids, _ = build_outcomes(client=robot_builds)
    d = hand_set_d(grids)
    assert d[0::2].mean() < d[1::2].mean()  # the hand-set d calls the failing blobs easier
    model = difficulty_model_fit(client=robot_builds)
    assert model.n_builds == 50 and model.failure_rate == 0.5
    learned, hand = model.comparison["learned"], model.comparison["hand_set"]
    assert learned["auc"] > hand["auc"] and learned["log_loss"] < hand["log_loss"]
    assert model.wins is True
    fitted = learned_difficulty_for(model)
    assert fitted is not None
    p = fitted.difficulty(grids)
    assert p[0::2].min() > p[1::2].max()  # every blob is predicted harder than any cross


def test_too_few_builds_or_one_outcome_fit_nothing(robot):
    client = robot[0]
    for n in range(MIN_BUILDS - 1):
        _finished(client, _blob(3, 3), success=n % 2 == 0, n=n)
    assert difficulty_model_fit(client=client) is None
    _finished(client, _blob(2, 2), success=True, n=99)  # enough builds, but all but ...
    assert RobotJob.objects.filter(client=client).count() == MIN_BUILDS
    assert difficulty_model_fit(client=client) is not None  # ... two outcomes: a fit


def test_a_model_that_did_not_win_or_a_setting_that_is_off_keeps_the_hand_set_d(
    robot_builds, settings
):
    model = difficulty_model_fit(client=robot_builds)
    settings.IMITATION_LEARNED_DIFFICULTY = False
    assert learned_difficulty_for(model) is None
    settings.IMITATION_LEARNED_DIFFICULTY = True
    model.wins = False
    assert learned_difficulty_for(model) is None


def test_the_d_candidate_is_the_argmin_of_the_learned_difficulty_when_given():
    version = services.goal_model_train(
        source=GoalModelVersion.Source.SYNTHETIC, synthetic={"n_per_class": 12, "random_state": 2}
    )
    from robots.learning import selectors

    pool = selectors.stored_candidate_pool(version)
    rows = pool.rows_of("tree")
    grids = pool.grids[rows].astype(np.int64)
    # a robot that fails on abutting blocks
    abut = grid_features(pool.grids.astype(np.int64))[:, 1]
    learned = LearnedDifficulty().fit(
        pool.grids.astype(np.int64), (abut > np.median(abut)).astype(int)
    )
    z = grids[0].tolist()
    plain = services.candidates_find(grid=z, class_name="tree", version=version)
    with_learned = services.candidates_find(
        grid=z, class_name="tree", version=version, learned_difficulty=learned
    )
    d = with_learned["candidates"][0]
    assert d["score"] == "d" and d["difficulty_source"] == "learned"
    best = int(np.argmin(learned.difficulty(grids)))
    assert d["grid"] == grids[best].tolist()
    assert d["learned_difficulty"] == pytest.approx(learned.difficulty(grids).min())
    assert plain["candidates"][0]["difficulty_source"] == "hand_set"
    assert with_learned["candidates"][1:] == plain["candidates"][1:]  # sd and vd unchanged
