"""Shape detectors against a plain loop over every window (seed 000, IV-B)."""

import numpy as np
import pytest

from robots.imitation.features import N_FEATURES, extract_features, feature_name


def reference_features(grid: np.ndarray) -> np.ndarray:
    """Obviously correct: visit every window of every size for every colour."""
    g = np.asarray(grid).reshape(9, 9)
    out = np.zeros((4, 529), dtype=np.int64)
    for k in range(4):
        colour = k + 1
        for r in range(9):
            for c in range(9):
                if g[r, c] == colour:
                    out[k, 0] += 1
        for n, offset in ((2, 1), (3, 17)):
            for top in range(9 - n + 1):
                for left in range(9 - n + 1):
                    code = 0
                    for r in range(n):
                        for c in range(n):
                            if g[top + r, left + c] == colour:
                                code += 2 ** (r * n + c)
                    out[k, offset + code] += 1
    return out


def test_matches_loop_reference_on_random_grids():
    rng = np.random.default_rng(0)
    # a mix of sparse and dense grids, all five cell codes
    grids = np.where(rng.random((40, 81)) < rng.random((40, 1)), rng.integers(1, 5, (40, 81)), 0)
    got = extract_features(grids)
    assert got.shape == (40, 4, N_FEATURES)
    assert got.dtype == np.uint8  # every count is at most 81
    for i in range(40):
        np.testing.assert_array_equal(got[i], reference_features(grids[i]))


def test_single_block_in_the_corner_and_bit_order():
    grid = np.zeros(81, dtype=int)
    grid[0] = 1  # red block at row 0, column 0
    grid[9 * 4 + 5] = 4  # blue block at row 4, column 5
    f = extract_features(grid)[0]
    assert f[0, 0] == 1 and f[3, 0] == 1 and f[1, 0] == 0
    # the corner block is the top-left cell (bit 0) of exactly one 2x2 and one 3x3 window
    assert f[0, 1 + 1] == 1 and f[0, 1 + 0] == 63
    assert f[0, 17 + 1] == 1 and f[0, 17 + 0] == 48
    # an inner blue block is seen at each of the four 2x2 and nine 3x3 cell positions
    for bit in range(4):
        assert f[3, 1 + 2**bit] == 1
    for bit in range(9):
        assert f[3, 17 + 2**bit] == 1
    # colours without blocks see only the empty pattern
    assert f[1, 1] == 64 and f[1, 17] == 49 and f[1].sum() == 64 + 49


def test_window_counts_sum_to_number_of_positions():
    rng = np.random.default_rng(1)
    f = extract_features(rng.integers(0, 5, (10, 81)))
    assert np.all(f[:, :, 1:17].sum(axis=2) == 64)
    assert np.all(f[:, :, 17:].sum(axis=2) == 49)


def test_accepts_9x9_and_rejects_bad_grids():
    rng = np.random.default_rng(2)
    grids = rng.integers(0, 5, (3, 81))
    np.testing.assert_array_equal(extract_features(grids.reshape(3, 9, 9)), extract_features(grids))
    with pytest.raises(ValueError, match="shape"):
        extract_features(np.zeros((2, 80), dtype=int))
    with pytest.raises(ValueError, match="0..4"):
        extract_features(np.full(81, 5))
    with pytest.raises(ValueError, match="integral"):
        extract_features(np.full(81, 0.5))


def test_feature_names():
    assert feature_name(0) == "1x1"
    assert feature_name(1 + 0b1001) == "2x2:0b1001"
    assert feature_name(17 + 7) == "3x3:0b000000111"
    with pytest.raises(ValueError):
        feature_name(529)


def test_batches_across_chunk_boundaries_match_the_loop_and_the_sparse_form():
    from robots.imitation.features import CHUNK_ROWS, N_WINDOWS, feature_indices

    rng = np.random.default_rng(3)
    n = 2 * CHUNK_ROWS + 5  # three chunks, the last one partial
    grids = np.where(rng.random((n, 81)) < rng.random((n, 1)), rng.integers(1, 5, (n, 81)), 0)
    dense = extract_features(grids)
    for i in (0, CHUNK_ROWS - 1, CHUNK_ROWS, n - 1):
        np.testing.assert_array_equal(dense[i], reference_features(grids[i]))
    # every input dtype gives the same counts; uint8 input is used as it is
    np.testing.assert_array_equal(extract_features(grids.astype(np.uint8)), dense)
    np.testing.assert_array_equal(extract_features(grids.astype(float)), dense)
    indices, cells = feature_indices(grids)
    assert indices.shape == (n, 4, N_WINDOWS) and indices.dtype == np.uint16
    assert indices.min() >= 1 and indices.max() <= 528
    rebuilt = np.zeros_like(dense, dtype=np.int64)
    for i in range(n):
        for k in range(4):
            rebuilt[i, k] = np.bincount(indices[i, k], minlength=N_FEATURES)
    rebuilt[:, :, 0] = cells
    np.testing.assert_array_equal(rebuilt, dense)


def test_uint8_grids_are_validated_too():
    with pytest.raises(ValueError, match="0..4"):
        extract_features(np.full((2, 81), 7, dtype=np.uint8))
    with pytest.raises(ValueError, match="0..4"):
        extract_features(np.full((2, 81), -1, dtype=np.int32))
    with pytest.raises(ValueError, match="shape"):
        extract_features(np.zeros((2, 80), dtype=np.uint8))
    assert extract_features(np.zeros((0, 81), dtype=np.uint8)).shape == (0, 4, N_FEATURES)
