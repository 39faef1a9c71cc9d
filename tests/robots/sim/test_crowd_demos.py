"""The simulated crowd of demonstrators and raters: shapes, labels, spam, ratings, ceiling."""

from collections import Counter

import numpy as np
import pytest

from robots.imitation.goal_model import GoalModel
from robots.sim.crowd_demos import (
    CLASS_VARIANTS,
    CLASSES,
    PART_SYNONYMS,
    PARTS,
    CrowdConfig,
    RaterConfig,
    WorkerStyle,
    accuracy_ceiling,
    crowd_demonstrations,
    distinct_up_to_translation,
    draw_model,
    duplicate_share,
    local_demonstrations,
    misspell,
    name_part,
    normalise_translation,
    satisfaction,
    simulate_ratings,
)

COLOURS = range(1, 5)


@pytest.fixture(scope="module")
def full():
    return crowd_demonstrations(60, random_state=11)


@pytest.fixture(scope="module")
def partial():
    return crowd_demonstrations(60, specified="partial", random_state=12)


def used_colours(grids):
    return np.stack([(grids == k).any(axis=1) for k in COLOURS], axis=1)


def same_up_to_translation(a, b):
    """Slow reference: is b some shift of a on the 9 x 9 board?"""
    a, b = a.reshape(9, 9), b.reshape(9, 9)
    for dr in range(-8, 9):
        for dc in range(-8, 9):
            shifted = np.zeros_like(a)
            src = a[max(0, -dr) : 9 - max(0, dr), max(0, -dc) : 9 - max(0, dc)]
            shifted[
                max(0, dr) : max(0, dr) + src.shape[0], max(0, dc) : max(0, dc) + src.shape[1]
            ] = src
            if (shifted > 0).sum() == (a > 0).sum() and np.array_equal(shifted, b):
                return True
    return False


def test_every_answer_fits_the_board_and_the_hit(full, partial):
    for demos in (full, partial):
        g = demos.grids
        assert g.shape == (540, 81) and g.min() >= 0 and g.max() <= 4
        per_colour = np.stack([(g == k).sum(axis=1) for k in COLOURS], axis=1)
        assert per_colour.max() <= 15 and np.all(per_colour.sum(axis=1) >= 1)
    # fully specified: the platform refuses colours the HIT does not name, spam included
    named = np.array([[bool(PARTS[c][k]) for k in range(4)] for c in full.classes])
    assert not np.any(used_colours(full.grids) & ~named)
    # every honest model has its class's required parts (e.g. a house always has a door)
    honest = ~full.spam
    for cls in CLASSES:
        rows = honest & (full.classes == cls)
        present = used_colours(full.grids[rows]).mean(axis=0)
        assert present.max() == 1.0  # the main part is always there


def test_translation_key_agrees_with_a_slow_reference():
    rng = np.random.default_rng(0)
    grids = np.stack([draw_model(str(rng.choice(CLASSES)), rng) for _ in range(40)])
    keys = normalise_translation(grids)
    for i in range(0, 40, 3):
        for j in range(i, 40, 7):
            assert (keys[i] == keys[j]) == same_up_to_translation(grids[i], grids[j])
    a = np.zeros((9, 9), dtype=int)
    a[2:4, 3:6] = 1
    b = np.roll(np.roll(a, 3, axis=0), -2, axis=1)
    assert normalise_translation([a.ravel(), b.ravel()])[0] == normalise_translation([b.ravel()])[0]


def test_models_of_a_class_are_nearly_all_distinct():
    demos = crowd_demonstrations(100, config=CrowdConfig(spam_share=0.0), random_state=3)
    for cls in CLASSES:
        assert distinct_up_to_translation(demos.grids[demos.classes == cls]) >= 95, cls


def test_one_tidy_worker_still_varies_a_lot():
    rng = np.random.default_rng(5)
    style = WorkerStyle(size=0.5, sloppiness=0.0, omit=0.0)
    for cls in CLASSES:
        grids = np.stack([draw_model(cls, rng, style) for _ in range(60)])
        assert distinct_up_to_translation(grids) >= 40, cls  # far more than two templates


def test_fully_specified_names_are_exactly_the_system_vocabulary(full):
    used = used_colours(full.grids)
    expected = np.array(
        [
            [PARTS[c][k] if u else "" for k, u in enumerate(row)]
            for c, row in zip(full.classes, used, strict=True)
        ]
    )
    np.testing.assert_array_equal(full.parts, expected)
    assert set(full.titles) <= set(CLASSES) | {""}
    assert all(t in ("", c) for t, c in zip(full.titles, full.classes, strict=True))


def test_partially_specified_names_vary_as_free_text(partial):
    honest = ~partial.spam
    used = used_colours(partial.grids)
    np.testing.assert_array_equal(partial.classes, np.repeat(CLASSES, 60))  # the HIT's class
    assert np.all((partial.parts != "") == used)  # a name for every colour used, only those
    names = partial.parts[honest][used[honest]]
    truth = partial.true_parts[honest][used[honest]]
    canonical = np.mean(names == truth)
    assert 0.2 < canonical < 0.75
    synonyms = {s.lower() for v in PART_SYNONYMS.values() for s in v}
    lowered = [n.lower() for n in names]
    assert sum(n in synonyms for n in lowered) > 0.1 * len(names)
    known = synonyms | {p for v in PARTS.values() for p in v}
    slips = [n for n in lowered if n not in known and " " not in n]
    assert len(slips) > 10  # misspellings
    assert any(n != n.lower() for n in names)  # case variants
    variants = {v.lower() for vs in CLASS_VARIANTS.values() for v in vs}
    titles = [t.lower() for t in partial.titles[honest]]
    assert sum(t in variants for t in titles) > 0.2 * len(titles)
    assert sum(t in CLASSES for t in titles) > 0.2 * len(titles)


def test_spam_keeps_the_hits_class_at_the_configured_share():
    for share in (0.0, 0.1, 0.3):
        demos = crowd_demonstrations(50, config=CrowdConfig(spam_share=share), random_state=4)
        np.testing.assert_array_equal(demos.classes, np.repeat(CLASSES, 50))
        assert demos.spam.sum() == round(share * 450)
        assert set(demos.spam_kind[demos.spam]) <= {"scatter", "minimal", "ring"}
        assert np.all(demos.spam_kind[~demos.spam] == "")
    spam = demos.spam
    # spam carries the HIT's names for the colours it used, like any fully specified answer
    for i in np.flatnonzero(spam)[:30]:
        used = used_colours(demos.grids[i : i + 1])[0]
        assert list(demos.parts[i]) == [
            p if u else "" for p, u in zip(PARTS[demos.classes[i]], used, strict=True)
        ]
    assert demos.quality[spam].max() < demos.quality[~spam].mean()


def test_duplicate_spam_comes_from_several_accounts_at_the_configured_rate():
    for ring in (0.0, 0.4, 0.8):
        config = CrowdConfig(spam_share=0.2, ring_share=ring)
        demos = crowd_demonstrations(60, config=config, random_state=7)
        assert abs(duplicate_share(demos) - ring) <= 0.08, ring
    rings = demos.spam_kind == "ring"
    by_grid = {}
    for i in np.flatnonzero(rings):
        by_grid.setdefault(demos.grids[i].tobytes(), []).append(i)
    for rows in by_grid.values():
        assert len(rows) >= 2
        assert len(set(demos.accounts[rows])) == len(rows)  # one submission per account
        assert len(set(demos.operators[rows])) == 1  # one person behind them


def test_same_seed_same_crowd_other_seed_other_crowd():
    a = crowd_demonstrations(8, specified="partial", random_state=21)
    b = crowd_demonstrations(8, specified="partial", random_state=21)
    c = crowd_demonstrations(8, specified="partial", random_state=22)
    for name in ("grids", "parts", "titles", "accounts", "quality", "spam_kind"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.grids, c.grids)
    r1 = simulate_ratings(a, random_state=1)
    r2 = simulate_ratings(a, random_state=1)
    np.testing.assert_array_equal(r1.rating, r2.rating)


def spearman(x, y):
    rx, ry = np.argsort(np.argsort(x)), np.argsort(np.argsort(y))
    return float(np.corrcoef(rx, ry)[0, 1])


def test_ratings_are_1_to_5_per_rate_hit_and_follow_the_latent_quality(full):
    config = RaterConfig(spam_share=0.0)
    ratings = simulate_ratings(full, config=config, random_state=2)
    assert set(np.unique(ratings.rating)) <= {1, 2, 3, 4, 5}
    assert len(set(np.unique(ratings.rating))) >= 4
    np.testing.assert_array_equal(np.bincount(ratings.model, minlength=len(full)), 5)
    for hit in np.unique(ratings.hit)[:20]:
        rows = ratings.hit == hit
        models = np.unique(ratings.model[rows])
        assert len(models) <= 10 and len(set(full.classes[models])) == 1
        assert len(np.unique(ratings.rater[rows])) == 5
    mean = satisfaction(ratings, len(full))
    assert spearman(mean, full.quality) > 0.6
    assert spearman(mean[~full.spam], full.quality[~full.spam]) > 0.4
    # random clickers break the link: the correlation comes from the taste model
    clicks = simulate_ratings(full, config=RaterConfig(spam_share=1.0), random_state=2)
    assert abs(spearman(satisfaction(clicks, len(full)), full.quality)) < 0.2


def test_local_demonstrators_are_careful_and_fully_specified(full):
    local = local_demonstrations(3, classes=CLASSES[:8], random_state=0)
    assert len(local) == 24 and local.source == "local" and not local.spam.any()
    np.testing.assert_array_equal(local.classes, np.tile(CLASSES[:8], 3))
    used = used_colours(local.grids)
    for i, cls in enumerate(local.classes):
        assert list(local.parts[i]) == [
            p if u else "" for p, u in zip(PARTS[cls], used[i], strict=True)
        ]
    assert local.quality.mean() > full.quality[~full.spam].mean()


def slow_ceiling(classes, parts, keys):
    """Reference: per key, predict the most frequent recorded label; count the hits."""

    def hits(labels, rows):
        groups = {}
        for i in rows:
            groups.setdefault(keys[i], Counter())[labels[i]] += 1
        return sum(max(c.values()) for c in groups.values())

    n = len(keys)
    out = {"class": hits(list(classes), range(n)) / n}
    used_hits = used_total = 0
    for k, colour in enumerate(("red", "yellow", "green", "blue")):
        col = [str(p) for p in parts[:, k]]
        out[colour] = hits(col, range(n)) / n
        rows = [i for i in range(n) if col[i]]
        used_hits += hits(col, rows)
        used_total += len(rows)
    out["all four"] = hits([tuple(r) for r in parts.tolist()], range(n)) / n
    out["missing"] = used_hits / used_total
    return out


def test_ceiling_is_the_bayes_optimal_accuracy_given_what_generated_the_data(full, partial):
    for demos in (full, partial):
        fast = demos.ceiling()
        slow = slow_ceiling(demos.classes, demos.parts, list(demos.oracle_keys()))
        assert fast.keys() == slow.keys()
        for name in fast:
            assert fast[name] == pytest.approx(slow[name])
        assert fast["all four"] <= min(fast[c] for c in ("red", "yellow", "green", "blue"))
    # without spam, fully specified labels are noise-free: nothing caps the accuracy
    clean = crowd_demonstrations(20, config=CrowdConfig(spam_share=0.0), random_state=1)
    assert all(v == 1.0 for v in clean.ceiling().values())
    # free text caps "all four" far below the fully specified ceiling ...
    assert partial.ceiling()["all four"] < full.ceiling()["all four"] - 0.3
    # ... and at least at the share of answers whose names all survived the noise
    honest = ~partial.spam
    survived = np.all(partial.parts[honest] == partial.true_parts[honest], axis=1)
    assert partial.ceiling()["all four"] >= survived.sum() / len(partial) - 1e-12
    # spam: a grid that says nothing about its class caps class accuracy
    assert full.ceiling()["class"] < 1.0


def test_a_trained_goal_model_stays_under_the_ceiling(partial):
    rng = np.random.default_rng(0)
    order = rng.permutation(len(partial))
    train, test = order[:430], order[430:]
    model = GoalModel().fit(partial.grids[train], partial.classes[train], partial.parts[train])
    acc = model.accuracy(partial.grids[test], partial.classes[test], partial.parts[test])
    ceiling = partial.ceiling()
    assert acc["all_four"] <= ceiling["all four"] + 0.05
    assert acc["class"] > 0.3  # the shapes still say what they are (chance is 1/9)


def test_names_and_slips():
    rng = np.random.default_rng(0)
    for word in ("wheel", "leaves", "petal", "center"):
        slips = {misspell(word, rng) for _ in range(30)}
        assert word not in slips and all(abs(len(s) - len(word)) <= 1 for s in slips)
    assert misspell("ab", rng) == "ab"
    exact = WorkerStyle(canonical=1.0, misspell=0.0)
    assert name_part("car", 4, rng, exact) == "wheel"
    loud = WorkerStyle(canonical=1.0, misspell=0.0, case="upper")
    assert name_part("house", 1, rng, loud) == "ROOF"


def test_bad_arguments():
    with pytest.raises(ValueError):
        crowd_demonstrations(0)
    with pytest.raises(ValueError):
        crowd_demonstrations(5, specified="some")
    with pytest.raises(ValueError):
        crowd_demonstrations(5, classes=["dragon"])
    with pytest.raises(ValueError):
        CrowdConfig(spam_share=1.5)
    with pytest.raises(ValueError):
        draw_model("dragon")
    with pytest.raises(ValueError):
        RaterConfig(n_raters=2)
    with pytest.raises(ValueError):
        accuracy_ceiling(["car"], [["a", "b", "c"]], ["k"])
