"""The candidate pool answers exactly as imitation as search does on the same rows."""

import numpy as np
import pytest

from robots.imitation.pool import CandidatePool, UnknownClassError, canonical_grids
from robots.imitation.search import SCORES, rank, visual_distance


def random_models(rng, n, box=9, density=0.4):
    g = np.zeros((n, 9, 9), dtype=int)
    size = rng.integers(1, box + 1, size=n)
    for i in range(n):
        h, w = rng.integers(1, size[i] + 1, size=2)
        top, left = rng.integers(0, 9 - h + 1), rng.integers(0, 9 - w + 1)
        cells = np.where(rng.random((h, w)) < density, rng.integers(1, 5, (h, w)), 0)
        g[i, top : top + h, left : left + w] = cells
    return g.reshape(n, 81)


def make_pool(rng, n=400, n_classes=3):
    grids = random_models(rng, n)
    grids[5] = 0  # an empty demonstration
    grids[7] = grids[6]  # exact duplicates: ties must go to the first row
    classes = np.array([f"class{i}" for i in rng.integers(0, n_classes, n)])
    classes[7] = classes[6]
    parts = np.array([[f"p{k}{rng.integers(3)}" for k in range(4)] for _ in range(n)])
    keys = [f"key-{i:04d}" for i in range(n)]
    return keys, grids, classes, parts


def search_path(grids, classes, satisfaction, z, class_name, lo_hi):
    """What the platform did per request: filter the class, rank it three times."""
    rows = np.flatnonzero([c.strip().casefold() == class_name.casefold() for c in classes])
    rankings = {
        s: rank(grids[rows], s, z=z, satisfaction=satisfaction[rows], satisfaction_range=lo_hi)
        for s in SCORES
    }
    return rows, rankings, visual_distance(grids[rows], z)


@pytest.mark.parametrize(("seed", "first", "group"), [(0, 256, 256), (1, 1, 5), (2, 8, 1)])
def test_query_equals_the_search_module(seed, first, group, monkeypatch):
    import robots.imitation.pool as pool_module

    # few rows scored before the bound prunes, small boxes with products of their own
    monkeypatch.setattr(pool_module, "_VD_FIRST", first)
    monkeypatch.setattr(pool_module, "_GROUP_ROWS", group)
    rng = np.random.default_rng(seed)
    keys, grids, classes, parts = make_pool(rng)
    pool = CandidatePool.build(keys, grids, classes, parts)
    satisfaction = rng.choice([0.0, 0.25, 0.5, 1.0], size=len(grids))  # ties in sd too
    zs = [grids[rng.integers(len(grids))], random_models(rng, 1)[0], np.zeros(81, int)]
    zs.append(grids[6])  # equals two demonstrations: v = 0 twice
    for z in zs:
        for class_name in ("class0", "CLASS1 ", str(classes[6])):
            answer = pool.query(z, class_name, satisfaction, satisfaction_range=(0.0, 1.0))
            rows, rankings, v = search_path(
                grids, classes, satisfaction, z, class_name.strip(), (0.0, 1.0)
            )
            np.testing.assert_array_equal(answer.rows, rows)
            assert [c.score for c in answer.candidates] == list(SCORES)
            for cand in answer.candidates:
                i = int(rankings[cand.score].order[0])
                assert cand.row == rows[i]
                assert cand.scores == {s: float(rankings[s].scores[i]) for s in SCORES}
                assert cand.visual_distance == v[i]
                assert cand.key == keys[rows[i]] and cand.grid == grids[rows[i]].tolist()
                assert cand.class_name == classes[rows[i]]
                assert cand.part_names == tuple(parts[rows[i]])
                assert cand.satisfaction == satisfaction[rows[i]]


def test_visual_distance_equals_the_search_module_for_every_row(monkeypatch):
    import robots.imitation.pool as pool_module

    monkeypatch.setattr(pool_module, "_GROUP_ROWS", 3)
    monkeypatch.setattr(pool_module, "_VD_ROWS", 64)  # several products per group
    rng = np.random.default_rng(4)
    keys, grids, classes, parts = make_pool(rng, n=300)
    pool = CandidatePool.build(keys, grids, classes)
    rows = np.arange(len(grids))
    for z in (grids[3], random_models(rng, 1, box=4)[0], np.zeros(81, int)):
        np.testing.assert_array_equal(pool.visual_distance(rows, z), visual_distance(grids, z))


def test_round_trip_through_bytes_answers_the_same():
    rng = np.random.default_rng(5)
    keys, grids, classes, parts = make_pool(rng, n=120)
    keys[3] = "ünïcode-kéy"
    pool = CandidatePool.build(keys, grids, classes, parts)
    back = CandidatePool.from_bytes(pool.to_bytes())
    assert len(back) == 120 and back.keys == tuple(keys)
    sat = rng.random(120) * 4 + 1
    z = grids[10]
    a, b = back.query(z, "class2", sat), pool.query(z, "class2", sat)
    assert a.candidates == b.candidates and a.rows.tolist() == b.rows.tolist()
    assert CandidatePool.from_bytes(pool.to_bytes(compress=False)).keys == tuple(keys)
    with pytest.raises(ValueError, match="archive"):
        CandidatePool.from_bytes(b"not an archive")


def test_lookups_and_errors():
    rng = np.random.default_rng(6)
    keys, grids, classes, parts = make_pool(rng, n=50)
    pool = CandidatePool.build(keys, grids, classes, parts)
    assert pool.index_of([keys[9], "missing", keys[0]]).tolist() == [9, -1, 0]
    sat = pool.align({keys[2]: 5.0, "missing": 1.0}, default=3.0)
    assert sat[2] == 5.0 and np.count_nonzero(sat != 3.0) == 1
    assert pool.query(grids[0], "class0").candidates[1].satisfaction == 3.0  # neutral default
    with pytest.raises(UnknownClassError, match="class0"):
        pool.query(grids[0], "no such class")
    with pytest.raises(ValueError, match="one value per pool row"):
        pool.query(grids[0], "class0", np.ones(3))
    bad = np.ones(50)
    bad[pool.rows_of("class0")[0]] = np.nan
    with pytest.raises(ValueError, match="finite"):
        pool.query(grids[0], "class0", bad)
    with pytest.raises(ValueError, match="distinct"):
        CandidatePool.build(["a"] * 50, grids, classes)
    with pytest.raises(ValueError, match="0..4"):
        CandidatePool.build(keys, np.full((50, 81), 9), classes)


def test_canonical_grids_are_translation_invariant():
    rng = np.random.default_rng(7)
    g = np.zeros((2, 9, 9), dtype=int)
    g[0, 2:5, 3:7] = rng.integers(1, 5, (3, 4))
    g[0, 2, 3] = g[0, 4, 6] = 1  # the box is exactly 3 x 4
    g[1, 5:8, 4:8] = g[0, 2:5, 3:7]  # the same model elsewhere
    canonical, extent = canonical_grids(g.reshape(2, 81))
    np.testing.assert_array_equal(canonical[0], canonical[1])
    assert extent.tolist() == [[3, 4], [3, 4]]
    assert canonical[0].reshape(9, 9)[:3, :4].tolist() == g[0, 2:5, 3:7].tolist()
    empty_c, empty_e = canonical_grids(np.zeros(81, int))
    assert not empty_c.any() and empty_e.tolist() == [[0, 0]]


def test_canonical_grids_in_chunks_equal_one_pass(monkeypatch):
    """Large pools are canonicalised in chunks (bounded memory); the result is the same."""
    import numpy as np

    from robots.imitation import pool as pool_module

    rng = np.random.default_rng(5)
    grids = (rng.random((300, 81)) < 0.25) * rng.integers(1, 5, (300, 81))
    whole = pool_module.canonical_grids(grids)
    monkeypatch.setattr(pool_module, "_CANONICAL_CHUNK", 64)
    chunked = pool_module.canonical_grids(grids)
    assert all(np.array_equal(a, b) for a, b in zip(whole, chunked, strict=True))
