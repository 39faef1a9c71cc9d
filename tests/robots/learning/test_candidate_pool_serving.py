"""The candidate pool stored with a goal model version, and the ratings cached beside it.

Built on real approved build and rate answers (through the ORM and ``hits.datasets``), so
the path without a pool (every request reads the demonstrations and the ratings) is the
reference the pool path must answer identically.
"""

from __future__ import annotations

from datetime import timedelta

import numpy as np
import pytest
from django.utils import timezone

from robots.imitation.goal_model import GoalModel
from robots.imitation.pool import CandidatePool
from robots.learning import selectors, services, training
from robots.learning.models import GoalModelVersion
from robots.learning.training import TrainingSet, fit_and_evaluate
from tests.robots.factories import _plain_user, build_answer, build_campaign, synthetic_demos

pytestmark = pytest.mark.django_db

CANDIDATES = "/api/v1/imitation/candidates/"


def rate_campaign():
    from hits.models import Campaign

    return Campaign.objects.create(
        kind="rate",
        title="Rate models",
        status="published",
        owner_user=_plain_user("requester-r"),
        assignment_duration=timedelta(minutes=10),
        lifetime=timedelta(days=3),
        auto_approval_delay=timedelta(days=1),
        config={},
    )


def rate_answer(campaign, ratings: dict[str, int], *, worker: str = "rater", status="approved"):
    """One HIT of the rate campaign with one answer rating ``{key: 1..5}``."""
    from hits.models import HIT, Assignment

    now = timezone.now()
    hit = HIT.objects.create(campaign=campaign, payload={"models": {}})
    return Assignment.objects.create(
        hit=hit,
        worker=_plain_user(worker),
        status=status,
        answer={"ratings": {k: int(v) for k, v in ratings.items()}},
        accepted_at=now - timedelta(minutes=5),
        deadline=now + timedelta(minutes=5),
        submitted_at=now,
        reviewed_at=now if status in ("approved", "rejected") else None,
    )


@pytest.fixture
def world():
    """36 approved build answers (nine classes), a few rated, and a trained version."""
    campaign = build_campaign()
    demos = synthetic_demos(4, random_state=5)
    keys = []
    for d in demos:
        answer = build_answer(
            campaign, grid=d.grid, class_name=d.class_name, part_names=d.part_names
        )
        keys.append(f"assignment:{answer.pk}")
    rates = rate_campaign()
    rng = np.random.default_rng(0)
    for n in range(3):  # three raters, each rating a third of the models
        chosen = rng.choice(len(keys), size=len(keys) // 3, replace=False)
        rate_answer(rates, {keys[i]: int(rng.integers(1, 6)) for i in chosen}, worker=f"r{n}")
    version = services.goal_model_train()
    return {"campaign": campaign, "rates": rates, "keys": keys, "demos": demos, "version": version}


def user_grids(demos, n=6):
    """User models: a few demonstrations, a shifted one and an empty grid."""
    grids = [list(d.grid) for d in demos[:n]]
    shifted = np.roll(np.array(demos[0].grid).reshape(9, 9), 1, axis=1).ravel()
    return [*grids, shifted.tolist(), [0] * 81]


# ------------------------------------------------------------------ training
def test_training_stores_the_pool_of_the_demonstrations_it_was_fitted_on(world):
    version = world["version"]
    blob = GoalModelVersion.objects.values_list("candidate_pool", flat=True).get(pk=version.pk)
    pool = CandidatePool.from_bytes(bytes(blob))
    assert len(pool) == version.training_size == len(world["keys"])
    assert pool.keys == tuple(world["keys"])
    by_key = dict(zip(world["keys"], world["demos"], strict=True))
    for row in (0, 7, len(pool) - 1):
        demo = by_key[pool.key(row)]
        assert tuple(pool.grids[row].tolist()) == demo.grid
        assert pool.class_names[pool.class_ids[row]] == demo.class_name
    assert version.metrics["candidate_pool"] == {
        "demonstrations": len(pool),
        "bytes": len(bytes(blob)),
    }


def test_lists_of_versions_leave_the_large_columns_unloaded(world, robot_api):
    listed = selectors.goal_model_versions().get(pk=world["version"].pk)
    assert {"parameters", "candidate_pool"} <= listed.get_deferred_fields()
    plain = GoalModelVersion.objects.get(pk=world["version"].pk)
    assert "candidate_pool" in plain.get_deferred_fields()
    body = robot_api.get(f"/api/v1/imitation/models/{world['version'].version}/").json()
    assert body["version"] == world["version"].version
    assert "candidate_pool" not in body and "parameters" not in body


def _two_fit_metrics(data: TrainingSet) -> dict:
    """The held-out figures as they were made before: a second fit on the 80 %."""
    test, train = training.held_out_split(len(data))
    probe = GoalModel(alpha=training.ALPHA).fit(
        data.grids[train], data.classes[train], data.parts[train]
    )
    return {
        "train": int(train.size),
        "test": int(test.size),
        "seed": training.SPLIT_SEED,
        **training._accuracies(probe, data, test),
    }


@pytest.mark.parametrize("n_per_class", [2, 15])
def test_one_fit_gives_the_held_out_metrics_of_a_second_fit(monkeypatch, n_per_class):
    demos = synthetic_demos(n_per_class, random_state=11)
    data = training.training_set_from_demonstrations(demos)
    expected = _two_fit_metrics(data)
    fits = []
    original = GoalModel.fit

    def counting(self, *args, **kwargs):
        fits.append(len(args[0]))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(GoalModel, "fit", counting)
    model, metrics = fit_and_evaluate(data)
    assert fits == [len(data)]  # one fit, on everything
    assert metrics["held_out"] == expected
    assert model.n_samples_fit_ == len(data)


# ---------------------------------------------------------------- candidates
def _both_paths(grid, class_name=None):
    kwargs = {"grid": grid} if class_name is None else {"grid": grid, "class_name": class_name}
    return services.candidates_find(**kwargs), services.candidates_find_without_pool(**kwargs)


def test_the_pool_answers_exactly_like_reading_every_demonstration(world):
    classes = sorted({d.class_name for d in world["demos"]})
    asked = 0
    for grid in user_grids(world["demos"]):
        fast, reference = _both_paths(grid)  # class inferred
        assert fast == reference
        for class_name in (classes[0], classes[4].upper(), f"  {classes[8]} "):
            fast, reference = _both_paths(grid, class_name)
            assert fast == reference
            asked += 1
    assert asked == 24
    # the ratings made it into the answers: some candidate is rated, unrated ones are 0.5
    answers = [
        services.candidates_find(grid=g, class_name=c)
        for g in user_grids(world["demos"])
        for c in classes
    ]
    chosen = [c for a in answers for c in a["candidates"]]
    assert any(c["ratings"] > 0 for c in chosen)
    assert all(c["satisfaction"] == 0.5 for c in chosen if c["ratings"] == 0)


def test_over_http_a_version_without_a_pool_answers_as_before(world, robot_api):
    grid = list(world["demos"][3].grid)
    with_pool = robot_api.post(CANDIDATES, {"grid": grid}, format="json")
    assert with_pool.status_code == 200, with_pool.content
    GoalModelVersion.objects.filter(pk=world["version"].pk).update(candidate_pool=None)
    selectors.clear_caches()
    without = robot_api.post(CANDIDATES, {"grid": grid}, format="json")
    assert without.status_code == 200
    assert without.json() == with_pool.json()
    assert with_pool.json()["pool_size"] == sum(
        d.class_name == with_pool.json()["class_name"] for d in world["demos"]
    )
    unknown = robot_api.post(CANDIDATES, {"grid": grid, "class_name": "dragon"}, format="json")
    GoalModelVersion.objects.filter(pk=world["version"].pk).update(
        candidate_pool=CandidatePool.build(["a:1", "a:2"], [[0] * 81] * 2, ["x", "y"]).to_bytes()
    )
    selectors.clear_caches()
    stored = robot_api.post(CANDIDATES, {"grid": grid, "class_name": "dragon"}, format="json")
    assert unknown.status_code == 404 and stored.status_code == 404
    assert "known classes: " in unknown.json()["detail"]
    assert "known classes: x, y." in stored.json()["detail"]


def test_requests_read_the_pool_once_and_the_ratings_only_when_they_change(
    world, robot_api, monkeypatch
):
    loads, reads = [], []
    original_load = CandidatePool.from_bytes.__func__
    original_scores = selectors.satisfaction_scores

    def counting_load(cls, data):
        loads.append(len(data))
        return original_load(cls, data)

    def counting_scores():
        reads.append(1)
        return original_scores()

    monkeypatch.setattr(CandidatePool, "from_bytes", classmethod(counting_load))
    monkeypatch.setattr(selectors, "satisfaction_scores", counting_scores)
    keys, demos = world["keys"], world["demos"]
    target = 5
    grid = list(demos[target].grid)
    body = {"grid": grid, "class_name": demos[target].class_name}

    def reference():
        """The answer of the path without a pool (its ratings read not counted)."""
        seen = len(reads)
        answer = services.candidates_find_without_pool(**body)
        del reads[seen:]
        return answer

    def sd_of_target():
        """The asked demonstration's satisfaction and ratings, as the sd candidate."""
        for _ in range(3):
            answer = robot_api.post(CANDIDATES, body, format="json").json()
        for c in answer["candidates"]:
            if c["key"] == keys[target]:
                return c["satisfaction"], c["ratings"]
        return None

    before = sd_of_target()
    assert len(loads) == 1 and len(reads) == 1  # three requests, one load, one read
    # a rating of 5 from ten more raters makes the target the best-liked of its class
    answers = [rate_answer(world["rates"], {keys[target]: 5}, worker=f"fan{i}") for i in range(10)]
    after = sd_of_target()
    assert len(reads) == 2 and len(loads) == 1
    assert after is not None and after != before and after[1] >= 10
    assert robot_api.post(CANDIDATES, body, format="json").json() == reference()
    # approved ratings taken back are noticed too
    from hits.models import Assignment

    Assignment.objects.filter(pk__in=[a.pk for a in answers[:4]]).update(status="rejected")
    assert sd_of_target()[1] == after[1] - 4
    assert len(reads) == 3
    assert robot_api.post(CANDIDATES, body, format="json").json() == reference()
    # a rate answer still waiting for review changes nothing
    rate_answer(world["rates"], {keys[target]: 1}, worker="late", status="submitted")
    sd_of_target()
    assert len(reads) == 3
    # back to a state seen before: its vector is still cached, nothing is read
    Assignment.objects.filter(pk__in=[a.pk for a in answers]).update(status="approved")
    assert sd_of_target() == after
    assert len(reads) == 3


def test_a_request_costs_the_same_few_queries_whatever_the_pool_size(
    world, robot_api, django_assert_max_num_queries
):
    grid = list(world["demos"][0].grid)
    robot_api.post(CANDIDATES, {"grid": grid}, format="json")  # loads pool and ratings
    # token authentication, the serving version and the ratings token (rate campaigns,
    # then one aggregate over their answers)
    with django_assert_max_num_queries(4):
        assert robot_api.post(CANDIDATES, {"grid": grid}, format="json").status_code == 200
    campaign = world["campaign"]
    for d in synthetic_demos(3, random_state=9):
        build_answer(campaign, grid=d.grid, class_name=d.class_name, part_names=d.part_names)
    services.goal_model_train()
    robot_api.post(CANDIDATES, {"grid": grid}, format="json")
    with django_assert_max_num_queries(4):
        body = robot_api.post(CANDIDATES, {"grid": grid}, format="json").json()
    assert body["model_version"] == world["version"].version + 1


def test_candidates_come_from_the_serving_versions_training_data(world, robot_api):
    """A build answer approved after training becomes a candidate with the next version."""
    demo = world["demos"][2]
    grid = list(demo.grid)
    body = {"grid": grid, "class_name": demo.class_name}
    before = robot_api.post(CANDIDATES, body, format="json").json()
    extra = build_answer(
        world["campaign"], grid=grid, class_name=demo.class_name, part_names=demo.part_names
    )
    assert robot_api.post(CANDIDATES, body, format="json").json() == before
    services.goal_model_train()
    after = robot_api.post(CANDIDATES, body, format="json").json()
    assert after["pool_size"] == before["pool_size"] + 1
    pool = selectors.stored_candidate_pool(selectors.serving_version())
    assert f"assignment:{extra.pk}" in pool.keys
    assert after == services.candidates_find_without_pool(**body)


@pytest.mark.parametrize("bad", [(0,) * 80, (0,) * 80 + (300,), (0,) * 80 + (-1,)])
def test_demonstrations_with_bad_grids_are_refused_not_wrapped(bad):
    good = synthetic_demos(2)
    broken = [
        *good[:3],
        type(good[0])(key="x:1", grid=bad, class_name="tree", part_names=good[0].part_names),
    ]
    with pytest.raises(ValueError, match="cell codes"):
        training.training_set_from_demonstrations(broken)
    data = training.training_set_from_demonstrations(good)
    assert data.grids.dtype == np.uint8
    assert data.grids.tolist() == [list(d.grid) for d in good]
