"""The synthetic demonstration generator: constraints, determinism, learnability."""

import numpy as np
import pytest

from robots.imitation.goal_model import GoalModel
from robots.imitation.synthetic import CLASSES, PARTS, make_demonstrations


def test_shapes_labels_and_block_limits():
    grids, classes, parts = make_demonstrations(30, random_state=1)
    assert grids.shape == (270, 81) and classes.shape == (270,) and parts.shape == (270, 4)
    assert grids.min() >= 0 and grids.max() <= 4
    per_colour = np.stack([(grids == k).sum(axis=1) for k in range(1, 5)], axis=1)
    assert per_colour.max() <= 15
    assert np.all(per_colour.sum(axis=1) >= 1)
    assert set(classes) <= set(CLASSES) and len(set(classes)) == 9
    assert np.any(parts == "")  # some colours are unused


def test_same_seed_same_data_other_seed_other_data():
    a = make_demonstrations(10, random_state=5)
    b = make_demonstrations(10, random_state=5)
    c = make_demonstrations(10, random_state=6)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0], c[0])


def test_without_spammers_labels_follow_the_blocks():
    grids, classes, parts = make_demonstrations(40, random_state=2, spam_rate=0.0)
    used = np.stack([(grids == k).any(axis=1) for k in range(1, 5)], axis=1)
    np.testing.assert_array_equal(used, parts != "")  # "" exactly when the colour is empty
    assert np.all(np.bincount(np.searchsorted(sorted(CLASSES), classes)) == 40)
    # workers vary: translated, jittered, synonyms, omitted optional parts
    cars = grids[classes == "car"]
    assert len({tuple(g) for g in cars}) > 20
    car_wheels = set(parts[classes == "car", 3])
    assert "wheel" in car_wheels and car_wheels - {"wheel"}
    assert set(parts[classes == "tree", 0]) >= {PARTS["tree"][0], ""}


def test_spammers_break_the_label_block_link():
    grids, _, parts = make_demonstrations(40, random_state=3, spam_rate=0.5)
    used = np.stack([(grids == k).any(axis=1) for k in range(1, 5)], axis=1)
    assert np.mean(np.any(used != (parts != ""), axis=1)) > 0.2


def test_goal_model_learns_the_synthetic_classes():
    grids, classes, parts = make_demonstrations(40, random_state=4)
    model = GoalModel().fit(grids[:300], classes[:300], parts[:300])
    assert model.score(grids[300:], classes[300:]) > 0.75  # chance is 1/9


def test_bad_arguments():
    with pytest.raises(ValueError):
        make_demonstrations(0)
    with pytest.raises(ValueError):
        make_demonstrations(5, spam_rate=1.5)
