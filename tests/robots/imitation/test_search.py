"""Imitation as search: difficulty, visual distance and the three paper scores."""

import numpy as np
import pytest

from robots.imitation.search import (
    MAX_BLOCKS,
    difficulty,
    normalised_visual_distance,
    rank,
    visual_distance,
)


def reference_distance(x, z):
    """Every offset on an unbounded canvas, cells compared one by one."""
    xs = {divmod(i, 9): int(v) for i, v in enumerate(x) if v}
    zs = {divmod(i, 9): int(v) for i, v in enumerate(z) if v}
    best = None
    for dy in range(-8, 9):
        for dx in range(-8, 9):
            moved = {(r + dy, c + dx): v for (r, c), v in xs.items()}
            cells = set(moved) | set(zs)
            diff = sum(moved.get(p, 0) != zs.get(p, 0) for p in cells)
            best = diff if best is None else min(best, diff)
    return best


def random_models(rng, n, box=9):
    g = np.zeros((n, 9, 9), dtype=int)
    g[:, :box, :box] = np.where(
        rng.random((n, box, box)) < 0.4, rng.integers(1, 5, (n, box, box)), 0
    )
    return g.reshape(n, 81)


def shift(grid, dy, dx):
    g = np.asarray(grid).reshape(9, 9)
    out = np.zeros_like(g)
    out[max(dy, 0) : 9 + min(dy, 0), max(dx, 0) : 9 + min(dx, 0)] = g[
        max(-dy, 0) : 9 - max(dy, 0), max(-dx, 0) : 9 - max(dx, 0)
    ]
    assert out.sum() == g.sum()  # nothing fell off
    return out.ravel()


def test_visual_distance_matches_reference():
    rng = np.random.default_rng(0)
    xs = random_models(rng, 12, box=6)
    z = random_models(rng, 1, box=7)[0]
    np.testing.assert_array_equal(visual_distance(xs, z), [reference_distance(x, z) for x in xs])


def test_visual_distance_invariant_to_translation_and_symmetric():
    rng = np.random.default_rng(1)
    xs = random_models(rng, 6, box=5)  # blocks in rows/cols 0..4: room to move by 4
    z = random_models(rng, 1, box=6)[0]
    base = visual_distance(xs, z)
    for dy, dx in [(4, 4), (0, 3), (2, 0), (1, 4)]:
        moved = np.array([shift(x, dy, dx) for x in xs])
        np.testing.assert_array_equal(visual_distance(moved, z), base)
        np.testing.assert_array_equal(visual_distance(xs, shift(z, min(dy, 3), 0)), base)
    for x, v in zip(xs, base, strict=True):
        assert visual_distance(z, x)[0] == v


def test_visual_distance_counts_colour_changes_and_missing_blocks():
    z = np.zeros(81, dtype=int)
    z[[40, 41, 42]] = 1  # three red blocks in a row
    x = shift(z, -3, 2).copy()
    assert visual_distance(x, z)[0] == 0
    x[np.flatnonzero(x)[0]] = 2  # one recoloured
    assert visual_distance(x, z)[0] == 1
    assert visual_distance(np.zeros(81, dtype=int), z)[0] == 3
    assert normalised_visual_distance(np.zeros(81, dtype=int), z)[0] == 1.0
    assert normalised_visual_distance(z, z)[0] == 0.0


def test_difficulty_grows_with_blocks_and_closeness_to_the_boundary():
    empty = np.zeros(81, dtype=int)
    centre = empty.copy()
    centre[40] = 3
    corner = empty.copy()
    corner[0] = 3
    full_row = empty.copy()
    full_row[36:45] = 1  # the middle row: 9 blocks
    d = difficulty(np.stack([empty, centre, corner, full_row]))
    np.testing.assert_allclose(
        d,
        [0.0, 0.5 / MAX_BLOCKS, 0.5 / MAX_BLOCKS + 0.5, 0.5 * 9 / 60 + 0.5 * (20 / 4) / 9],
    )
    assert d.min() >= 0.0 and d.max() <= 1.0
    np.testing.assert_allclose(difficulty(corner, w_n=1.0, w_b=0.0), [1 / 60])
    with pytest.raises(ValueError):
        difficulty(corner, w_n=-1)


def test_the_three_scores_use_the_paper_weights():
    rng = np.random.default_rng(2)
    xs = random_models(rng, 8, box=6)
    z = xs[3]
    sat = rng.uniform(1, 5, 8)
    d = difficulty(xs)
    r = rank(xs, "d")
    np.testing.assert_allclose(r.scores, d)
    assert r.order[0] == np.argmin(d) and np.all(np.diff(r.scores[r.order]) >= 0)
    r = rank(xs, "sd", satisfaction=sat)
    np.testing.assert_allclose(r.scores, 0.5 * d + 0.5 * (1 - (sat - 1) / 4))
    r = rank(xs, "vd", z=z)
    np.testing.assert_allclose(r.scores, 0.25 * d + 0.75 * normalised_visual_distance(xs, z))
    assert r.scores[3] == pytest.approx(0.25 * d[3])  # z itself: no visual distance


def test_sd_prefers_the_liked_model_and_vd_the_similar_one():
    easy = np.zeros(81, dtype=int)
    easy[40] = 1
    hard = np.zeros(81, dtype=int)
    hard[[30, 31, 32, 39, 40, 41, 48, 49, 50]] = 2
    xs = np.stack([easy, hard])
    assert rank(xs, "d").order.tolist() == [0, 1]
    assert rank(xs, "sd", satisfaction=[1.0, 5.0]).order.tolist() == [1, 0]
    assert rank(xs, "vd", z=shift(hard, 2, 2)).order.tolist() == [1, 0]


def test_missing_inputs_raise_clear_errors():
    xs = np.zeros((2, 81), dtype=int)
    with pytest.raises(ValueError, match="satisfaction"):
        rank(xs, "sd")
    with pytest.raises(ValueError, match="satisfaction"):
        rank(xs, "sd", satisfaction=[3.0])
    with pytest.raises(ValueError, match="needs z"):
        rank(xs, "vd")
    with pytest.raises(ValueError, match="score must be"):
        rank(xs, "best")
