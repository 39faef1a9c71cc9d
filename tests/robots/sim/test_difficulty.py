"""Difficulty of block models: features, metrics, the learned logistic model, evaluation."""

import json

import numpy as np
import pytest

from robots.imitation import search
from robots.sim.difficulty import (
    FEATURES,
    L2LogisticRegression,
    LearnedDifficulty,
    compare_difficulty,
    evaluate_outcomes,
    grid_features,
    hand_set_difficulty,
    log_loss,
    roc_auc,
)


def random_models(rng, n):
    """Half scattered models, half compact blobs grown cell by cell (many abutting pairs)."""
    grids = np.zeros((n, 81), dtype=int)
    for i in range(n):
        k = int(rng.integers(1, 30))
        if i % 2:
            cells = rng.choice(81, size=k, replace=False)
        else:
            cells = {int(rng.integers(81))}
            while len(cells) < k:
                r, c = divmod(int(rng.choice(sorted(cells))), 9)
                dr, dc = [(0, 1), (0, -1), (1, 0), (-1, 0)][int(rng.integers(4))]
                if 0 <= r + dr < 9 and 0 <= c + dc < 9:
                    cells.add((r + dr) * 9 + c + dc)
            cells = np.array(sorted(cells))
        grids[i, cells] = rng.integers(1, 5, size=len(cells))
    return grids


def reference_features(grid):
    """Every feature by looping over cells, one grid at a time."""
    filled = {divmod(i, 9) for i, v in enumerate(grid) if v}

    def near(r, c):
        return max(abs(r - 4), abs(c - 4)) / 4

    n = len(filled)
    ab = [
        (p, q) for p in filled for q in filled if p < q and abs(p[0] - q[0]) + abs(p[1] - q[1]) == 1
    ]
    diag = [
        (p, q)
        for p in filled
        for q in filled
        if p < q and abs(p[0] - q[0]) == abs(p[1] - q[1]) == 1
    ]
    nb = {
        p: sum((p[0] + dr, p[1] + dc) in filled for dr, dc in ((0, 1), (0, -1), (1, 0), (-1, 0)))
        for p in filled
    }
    sandwiched = sum(
        ((r, c - 1) in filled and (r, c + 1) in filled)
        or ((r - 1, c) in filled and (r + 1, c) in filled)
        for r, c in filled
    )
    seen, comps = set(), 0
    for p in filled:
        if p in seen:
            continue
        comps += 1
        stack = [p]
        while stack:
            r, c = stack.pop()
            if (r, c) in seen or (r, c) not in filled:
                continue
            seen.add((r, c))
            stack += [(r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)]
    run = 0
    for r, c in filled:
        for dr, dc in ((0, 1), (1, 0)):
            k = 0
            while (r + k * dr, c + k * dc) in filled:
                k += 1
            run = max(run, k)
    if filled:
        rows = [p[0] for p in filled]
        cols = [p[1] for p in filled]
        fill = n / ((max(rows) - min(rows) + 1) * (max(cols) - min(cols) + 1))
    else:
        fill = 0.0
    close = [near(*p) for p in filled]
    return [
        n,
        len(ab),
        len(diag),
        sum(close) / n if n else 0.0,
        max(close, default=0.0),
        sum(x == 1.0 for x in close),
        sum((near(*p) + near(*q)) / 2 for p, q in ab),
        sandwiched,
        sum(v >= 3 for v in nb.values()),
        comps,
        fill,
        run,
    ]


def test_features_match_a_cell_by_cell_reference():
    grids = random_models(np.random.default_rng(0), 40)
    grids[0] = 0  # an empty model
    X = grid_features(grids)
    assert X.shape == (40, len(FEATURES))
    expected = np.array([reference_features(g) for g in grids], dtype=float)
    np.testing.assert_allclose(X, expected, atol=1e-12)


def test_hand_set_difficulty_is_the_imitation_search_score():
    grids = random_models(np.random.default_rng(1), 10)
    assert hand_set_difficulty is search.difficulty
    np.testing.assert_allclose(
        grid_features(grids)[:, FEATURES.index("mean_boundary")],
        (hand_set_difficulty(grids, w_n=0, w_b=1)),
    )


def reference_auc(y, s):
    pos = [b for a, b in zip(y, s, strict=True) if a]
    neg = [b for a, b in zip(y, s, strict=True) if not a]
    wins = sum(1.0 if p > q else 0.5 if p == q else 0.0 for p in pos for q in neg)
    return wins / (len(pos) * len(neg))


def test_auc_and_log_loss_match_their_definitions():
    rng = np.random.default_rng(2)
    y = rng.integers(0, 2, 200)
    s = np.round(rng.random(200) + 0.3 * y, 1)  # coarse scores: many ties
    assert roc_auc(y, s) == pytest.approx(reference_auc(y, s), abs=1e-12)
    assert roc_auc(y, -s) == pytest.approx(1 - reference_auc(y, s), abs=1e-12)
    p = rng.random(200)
    expected = -np.mean([np.log(q) if t else np.log(1 - q) for t, q in zip(y, p, strict=True)])
    assert log_loss(y, p) == pytest.approx(expected, rel=1e-12)
    with pytest.raises(ValueError):
        roc_auc(np.ones(5), np.arange(5.0))


def penalised_objective(X, y, w, b, alpha):
    z = X @ w + b
    return np.sum(np.log1p(np.exp(z)) - y * z) + alpha / 2 * w @ w


def test_logistic_fit_is_the_minimum_of_the_penalised_likelihood():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(300, 4))
    y = (rng.random(300) < 1 / (1 + np.exp(-(X @ [1.5, -2.0, 0.0, 0.5] + 0.3)))).astype(int)
    model = L2LogisticRegression(alpha=2.0).fit(X, y)
    theta = np.r_[model.coef_, model.intercept_]
    f0 = penalised_objective(X, y, model.coef_, model.intercept_, 2.0)
    for k in range(5):  # every coordinate direction goes uphill
        for h in (1e-3, -1e-3):
            t = theta.copy()
            t[k] += h
            assert penalised_objective(X, y, t[:-1], t[-1], 2.0) > f0
    proba = model.predict_proba(X)
    assert proba.shape == (300, 2)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    # the penalty shrinks the weights
    strong = L2LogisticRegression(alpha=1e4).fit(X, y)
    assert np.linalg.norm(strong.coef_) < 0.1 * np.linalg.norm(model.coef_)


def boundary_outcomes(rng, n):
    grids = random_models(rng, n)
    d_b = hand_set_difficulty(grids, w_n=0, w_b=1)
    failed = (rng.random(n) < 1 / (1 + np.exp(-10 * (d_b - 0.6)))).astype(int)
    return grids, failed


def test_learned_difficulty_beats_a_constant_when_failures_follow_boundary_closeness():
    rng = np.random.default_rng(4)
    g_tr, y_tr = boundary_outcomes(rng, 300)
    g_te, y_te = boundary_outcomes(rng, 300)
    model = LearnedDifficulty(alpha=1.0).fit(g_tr, y_tr)
    p = model.difficulty(g_te)
    constant = np.full(len(y_te), y_tr.mean())
    assert log_loss(y_te, p) < log_loss(y_te, constant) - 0.05
    assert roc_auc(y_te, p) > 0.7
    # one block: the predicted difficulty grows from the centre cell to a corner
    single = np.zeros((3, 81), dtype=int)
    single[[0, 1, 2], [40, 20, 0]] = 1
    d = model.difficulty(single)
    assert d[0] < d[1] < d[2]


def test_comparison_prefers_the_learned_model_when_abutting_blocks_cause_failures():
    rng = np.random.default_rng(5)
    grids = random_models(rng, 600)
    ab = grid_features(grids)[:, FEATURES.index("abutting_pairs")]
    failed = (rng.random(600) < 1 / (1 + np.exp(-(ab - 12) / 3))).astype(int)
    report = evaluate_outcomes(grids, failed, test_fraction=0.5, random_state=0)
    json.dumps(report)  # plain types only
    assert report["n_test"] == 300 and report["n_train"] == 300
    assert report["learned"]["auc"] > report["hand_set"]["auc"]
    assert report["learned"]["log_loss"] < report["constant"]["log_loss"]
    assert report["winner"] == {"log_loss": "learned", "auc": "learned"}
    averaged = evaluate_outcomes(grids, failed, n_splits=4, random_state=1)
    json.dumps(averaged)
    assert len(averaged["splits"]) == 4
    assert averaged["learned"]["auc"] == pytest.approx(
        np.mean([s["learned"]["auc"] for s in averaged["splits"]])
    )
    assert averaged["winner"]["auc"] == "learned"
    refit = LearnedDifficulty.from_dict(averaged["model"])  # fitted on all 600 builds
    assert roc_auc(failed, refit.difficulty(grids)) > 0.7


def test_comparison_when_the_hand_set_score_is_the_truth():
    rng = np.random.default_rng(6)
    g_tr, g_te = random_models(rng, 400), random_models(rng, 400)
    y_tr, y_te = (
        (rng.random(400) < 1 / (1 + np.exp(-12 * (hand_set_difficulty(g) - 0.35)))).astype(int)
        for g in (g_tr, g_te)
    )
    report = compare_difficulty(g_tr, y_tr, g_te, y_te)
    assert report["hand_set"]["auc"] > 0.6
    assert report["hand_set"]["log_loss"] < report["constant"]["log_loss"]
    assert report["hand_set_map"]["a"] > 0  # harder by d means more failures


def test_learned_model_round_trips_through_json():
    rng = np.random.default_rng(7)
    grids, failed = boundary_outcomes(rng, 100)
    model = LearnedDifficulty(alpha=0.5, features=("n_blocks", "mean_boundary")).fit(grids, failed)
    again = LearnedDifficulty.from_dict(json.loads(json.dumps(model.to_dict())))
    np.testing.assert_allclose(again.difficulty(grids), model.difficulty(grids))
    with pytest.raises(ValueError):
        LearnedDifficulty(features=("wingspan",)).fit(grids, failed)
