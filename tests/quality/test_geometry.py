"""Outline geometry: polygon checks, masks, IoU, matching and merging workers' outlines.

Hand-computed masks use the rule of the module: a pixel (row r, column c) is the square
[c, c+1) x [r, r+1) and belongs to a polygon when more than half of it is covered.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdplatform.quality.geometry import (
    OutlineConsensus,
    PolygonError,
    image_done,
    iou,
    iou_matrix,
    mask_to_polygons,
    polygon_area,
    polygon_errors,
    rasterize,
    rasterize_polygon,
    validate_polygon,
    validate_polygons,
)

# ------------------------------------------------------------------------- references


def _inside(x: float, y: float, poly: list[tuple[float, float]]) -> bool:
    """Even-odd ray casting, one point at a time (slow, obviously correct)."""
    hit = False
    n = len(poly)
    for i in range(n):
        (x1, y1), (x2, y2) = poly[i], poly[(i + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            hit = not hit
    return hit


def _coverage(poly: list[tuple[float, float]], height: int, width: int, s: int = 8) -> np.ndarray:
    """Share of every pixel covered, from s x s point samples per pixel, in plain Python."""
    cov = np.zeros((height, width))
    for r in range(height):
        for c in range(width):
            k = sum(
                _inside(c + (i + 0.5) / s, r + (j + 0.5) / s, poly)
                for i in range(s)
                for j in range(s)
            )
            cov[r, c] = k / (s * s)
    return cov


def _star(rng: np.random.Generator, cx: float, cy: float, radius: float, n: int = 24) -> np.ndarray:
    """A simple (star-shaped) polygon: vertices sorted by angle around (cx, cy)."""
    angles = np.sort(rng.uniform(0, 2 * math.pi, n))
    radii = radius * rng.uniform(0.6, 1.0, n)
    return np.stack([cx + radii * np.cos(angles), cy + radii * np.sin(angles)], axis=1)


def _ellipse(cx: float, cy: float, a: float, b: float, n: int = 48) -> np.ndarray:
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.stack([cx + a * np.cos(t), cy + b * np.sin(t)], axis=1)


def _noisy(rng: np.random.Generator, poly: np.ndarray, sigma: float) -> np.ndarray:
    """A worker's outline: every vertex off by Gaussian noise, plus a small overall shift."""
    return poly + rng.normal(0, sigma, poly.shape) + rng.normal(0, sigma / 2, 2)


# ------------------------------------------------------------------------- validation


def test_a_fine_polygon_is_accepted_and_a_closing_vertex_is_dropped() -> None:
    square = [(10, 10), (50, 10), (50, 40), (10, 40)]
    assert validate_polygon(square, 64, 48).tolist() == [list(p) for p in square]
    closed = validate_polygon([*square, square[0]], 64, 48)
    assert len(closed) == 4
    concave = [(0, 0), (30, 0), (30, 30), (20, 30), (20, 10), (0, 10)]  # an L, edges on the border
    assert len(validate_polygon(concave, 30, 30)) == 6


def test_self_intersection_names_the_polygon_and_the_crossing_edge() -> None:
    good = [(1, 1), (20, 1), (20, 20)]
    bow_tie = [(10, 10), (40, 40), (40, 10), (10, 40)]  # edge 1->2 crosses edge 3->4
    with pytest.raises(PolygonError) as caught:
        validate_polygons([good, bow_tie], 64, 64)
    error = caught.value
    assert error.polygon == 1 and error.vertex == 0
    assert isinstance(error, ValueError)
    assert "polygon 2" in str(error) and "cross" in str(error)
    assert "vertex 1 to 2" in str(error) and "vertex 3 to 4" in str(error)


def test_touching_itself_is_a_self_intersection() -> None:
    # Vertex 4 (index 3) lies on the edge from vertex 1 to vertex 2.
    pinched = [(0, 0), (20, 0), (20, 20), (10, 0), (0, 20)]
    with pytest.raises(PolygonError, match="cross"):
        validate_polygon(pinched, 32, 32)


def test_an_outline_turning_back_on_itself_is_refused_at_that_vertex() -> None:
    spike = [(0, 0), (20, 0), (20, 20), (20, 30), (20, 25), (0, 20)]
    with pytest.raises(PolygonError) as caught:
        validate_polygon(spike, 32, 32, index=3)
    assert (caught.value.polygon, caught.value.vertex) == (3, 3)


def test_a_vertex_outside_the_image_is_named() -> None:
    poly = [(5, 5), (30, 5), (30.5, 20), (5, 20)]
    with pytest.raises(PolygonError) as caught:
        validate_polygon(poly, 30, 40, index=2)
    assert (caught.value.polygon, caught.value.vertex) == (2, 2)
    assert "outside the 30×40 image" in str(caught.value)
    with pytest.raises(PolygonError) as caught:
        validate_polygon([(5, 5), (20, 5), (20, -0.1)], 30, 40)
    assert caught.value.vertex == 2
    # On the edge is inside.
    validate_polygon([(0, 0), (30, 0), (30, 40)], 30, 40)


def test_too_small_too_few_and_repeated_vertices() -> None:
    with pytest.raises(PolygonError) as caught:
        validate_polygon([(1, 1), (4, 1), (4, 4), (1, 4)], 10, 10, min_area=16)  # 9 px²
    assert caught.value.vertex is None and "too small" in str(caught.value)
    assert len(validate_polygon([(1, 1), (5, 1), (5, 5), (1, 5)], 10, 10, min_area=16)) == 4
    with pytest.raises(PolygonError, match="at least 3 vertices") as caught:
        validate_polygon([(1, 1), (5, 5)], 10, 10)
    assert caught.value.vertex is None
    with pytest.raises(PolygonError) as caught:
        validate_polygon([(1, 1), (8, 1), (8, 1), (8, 8)], 10, 10)
    assert caught.value.vertex == 2 and "same point as vertex 2" in str(caught.value)
    with pytest.raises(PolygonError) as caught:
        validate_polygon([(1, 1), (8, 1), (float("nan"), 8)], 10, 10)
    assert caught.value.vertex == 2
    with pytest.raises(PolygonError):
        validate_polygon("not a polygon", 10, 10)


def test_polygon_errors_lists_every_bad_polygon() -> None:
    polygons = [
        [(1, 1), (20, 1), (20, 20)],
        [(1, 1), (2, 1), (2, 2)],  # too small
        [(10, 10), (40, 40), (40, 10), (10, 40)],  # crosses
        [(1, 1), (20, 1), (20, 20), (1, 20)],
    ]
    errors = polygon_errors(polygons, 64, 64)
    assert [e.polygon for e in errors] == [1, 2]


def test_random_simple_polygons_pass_and_swapping_two_vertices_makes_them_cross() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        validate_polygon(_star(rng, 50, 50, 40), 100, 100)
        # A convex polygon is simple; swapping vertices i and j (not neighbours, and not
        # j = i - 2 around the ring) makes the chords (i-1, j) and (i, j+1) cross.
        n = int(rng.integers(5, 12))
        poly = _ellipse(50, 50, 40, 30, n)
        validate_polygon(poly, 100, 100)
        i = int(rng.integers(0, n - 3))
        j = int(rng.integers(i + 2, n - 1 if i == 0 else n))
        if j - i > n - 3:
            continue
        swapped = poly.copy()
        swapped[[i, j]] = swapped[[j, i]]
        with pytest.raises(PolygonError, match="cross"):
            validate_polygon(swapped, 100, 100)


# ---------------------------------------------------------------------- rasterisation


def test_rectangle_with_integer_corners_gives_exactly_its_pixels() -> None:
    mask = rasterize_polygon([(1, 1), (5, 1), (5, 4), (1, 4)], 6, 7)
    expected = np.zeros((6, 7), dtype=bool)
    expected[1:4, 1:5] = True  # rows 1..3, columns 1..4: 12 pixels = the area
    assert np.array_equal(mask, expected)


def test_partly_covered_pixels_count_when_more_than_half_is_covered() -> None:
    # Columns 1 and 4 are 3/4 covered (in), rows 1 and 3 too.
    wide = rasterize_polygon([(1.25, 1.25), (4.75, 1.25), (4.75, 3.75), (1.25, 3.75)], 6, 7)
    expected = np.zeros((6, 7), dtype=bool)
    expected[1:4, 1:5] = True
    assert np.array_equal(wide, expected)
    # Now columns 1 and 4 are 1/4 covered (out); row 1 is 1/4 (out), row 3 is 3/4 (in).
    narrow = rasterize_polygon([(1.75, 1.75), (4.25, 1.75), (4.25, 3.75), (1.75, 3.75)], 6, 7)
    expected = np.zeros((6, 7), dtype=bool)
    expected[2:4, 2:4] = True
    assert np.array_equal(narrow, expected)


def test_triangle_against_a_hand_computed_mask() -> None:
    # x + y <= 6.5: pixel (r, c) with c + r <= 5 is at least 7/8 covered, c + r = 6 only 1/8.
    mask = rasterize_polygon([(0, 0), (6.5, 0), (0, 6.5)], 8, 8)
    rows, cols = np.indices((8, 8))
    assert np.array_equal(mask, rows + cols <= 5)
    # The same triangle flipped (vertex order reversed) gives the same mask.
    assert np.array_equal(rasterize_polygon([(0, 6.5), (6.5, 0), (0, 0)], 8, 8), mask)


def test_concave_polygon_and_clipping_at_the_image_edge() -> None:
    ell = [(0, 0), (6, 0), (6, 2), (2, 2), (2, 5), (0, 5)]
    mask = rasterize_polygon(ell, 6, 8)
    expected = np.zeros((6, 8), dtype=bool)
    expected[0:2, 0:6] = True
    expected[2:5, 0:2] = True
    assert np.array_equal(mask, expected)
    # Half of this square is outside the image: only the inside part is set.
    clipped = rasterize_polygon([(-4, -4), (3, -4), (3, 3), (-4, 3)], 5, 5)
    expected = np.zeros((5, 5), dtype=bool)
    expected[0:3, 0:3] = True
    assert np.array_equal(clipped, expected)


def test_random_polygons_match_a_per_pixel_coverage_reference() -> None:
    rng = np.random.default_rng(7)
    for _ in range(4):
        poly = _star(rng, 12, 10, 9, n=9)
        mask = rasterize_polygon(poly, 20, 24)
        coverage = _coverage([tuple(p) for p in poly], 20, 24)
        clear = np.abs(coverage - 0.5) > 0.2  # pixels that are clearly in or out
        assert np.array_equal(mask[clear], coverage[clear] > 0.5)
        assert abs(mask.sum() - polygon_area(poly)) < 0.1 * polygon_area(poly)


def test_rasterize_is_the_union_and_plain_fillpoly_is_available() -> None:
    a = [(1, 1), (5, 1), (5, 5), (1, 5)]
    b = [(3, 3), (7, 3), (7, 7), (3, 7)]
    union = rasterize([a, b], 8, 8)
    assert np.array_equal(union, rasterize_polygon(a, 8, 8) | rasterize_polygon(b, 8, 8))
    assert union.sum() == 16 + 16 - 4
    plain = rasterize_polygon(a, 8, 8, subsample=1)  # OpenCV's rounding grows it by a pixel
    assert plain.sum() > 16 and plain[1:5, 1:5].all()


def test_mask_to_polygons_round_trips_and_orders_parts_by_size() -> None:
    rng = np.random.default_rng(1)
    big = rasterize_polygon(_star(rng, 60, 50, 35), 100, 140)
    small = rasterize_polygon(_ellipse(120, 30, 10, 8), 100, 140)
    parts = mask_to_polygons(big | small)
    assert len(parts) == 2
    assert iou(rasterize_polygon(parts[0], 100, 140), big) > 0.95
    assert iou(rasterize_polygon(parts[1], 100, 140), small) > 0.85
    simplified = mask_to_polygons(big, tolerance=1.5)[0]
    assert len(simplified) < len(parts[0])
    assert iou(rasterize_polygon(simplified, 100, 140), big) > 0.9
    single = np.zeros((5, 5), dtype=bool)
    single[2, 2] = True
    assert mask_to_polygons(single) == []


# -------------------------------------------------------------------------------- IoU


def test_iou_by_hand_and_iou_matrix_against_pairwise() -> None:
    a = np.zeros((4, 4), dtype=bool)
    b = np.zeros((4, 4), dtype=bool)
    a[0:2, 0:2] = True  # 4 px
    b[1:3, 1:3] = True  # 4 px, 1 shared
    assert iou(a, b) == pytest.approx(1 / 7)
    assert iou(a, a) == 1.0 and iou(np.zeros((2, 2)), np.zeros((2, 2))) == 0.0
    with pytest.raises(ValueError):
        iou(a, np.zeros((3, 3)))
    rng = np.random.default_rng(0)
    left = rng.random((3, 9, 11)) < 0.4
    right = rng.random((4, 9, 11)) < 0.6
    matrix = iou_matrix(left, right)
    assert matrix.shape == (3, 4)
    for i in range(3):
        for j in range(4):
            assert matrix[i, j] == pytest.approx(iou(left[i], right[j]))


# -------------------------------------------------------------------------- consensus

H, W = 240, 320
TRUTH = {
    "mug": _ellipse(75, 75, 55, 45),
    "box": np.array([(170, 30), (300, 45), (290, 160), (180, 150)], dtype=float),
    "can": _ellipse(230, 200, 50, 30),
}


def _workers(rng: np.random.Generator, sigma: float = 2.5) -> list[list[np.ndarray]]:
    """Three workers outline the three objects in different orders, with noise."""
    names = list(TRUTH)
    out = []
    for _ in range(3):
        order = rng.permutation(len(names))
        out.append([_noisy(rng, TRUTH[names[i]], sigma) for i in order])
    return out


@pytest.mark.parametrize("seed", range(5))
def test_three_noisy_outlines_merge_into_the_true_mask(seed: int) -> None:
    rng = np.random.default_rng(seed)
    outlines = _workers(rng)
    model = OutlineConsensus().fit(outlines, (H, W))
    assert len(model.objects_) == 3
    truths = {k: rasterize_polygon(v, H, W) for k, v in TRUTH.items()}
    for obj in model.objects_:
        assert obj.support == 3
        assert sorted(w for w, _ in obj.members) == [0, 1, 2]
        best = max(truths.values(), key=lambda t: iou(obj.mask, t))
        assert iou(obj.mask, best) >= 0.9
        members = [rasterize_polygon(outlines[w][i], H, W) for w, i in obj.members]
        # The consensus is closer to the truth than the workers are on average.
        assert iou(obj.mask, best) > np.mean([iou(m, best) for m in members])
        # Agreement is the mean IoU of the members with the consensus.
        assert obj.agreement == pytest.approx(np.mean([iou(m, obj.mask) for m in members]))
        assert 0.8 < obj.agreement < 1.0


def test_sloppier_workers_give_lower_agreement() -> None:
    careful = OutlineConsensus().fit(_workers(np.random.default_rng(2), 2.0), (H, W))
    sloppy = OutlineConsensus().fit(_workers(np.random.default_rng(2), 8.0), (H, W))
    assert np.mean([o.agreement for o in sloppy.objects_]) < np.mean(
        [o.agreement for o in careful.objects_]
    )


def test_objects_seen_by_only_some_workers() -> None:
    rng = np.random.default_rng(5)
    outlines = _workers(rng)
    outlines[2] = outlines[2][:2]  # worker 2 missed one object
    extra = _ellipse(60, 200, 25, 20)
    outlines[1].append(extra)  # only worker 1 saw a fourth object
    model = OutlineConsensus().fit(outlines, (H, W))
    supports = sorted(o.support for o in model.objects_)
    assert supports == [1, 2, 3, 3]
    lone = next(o for o in model.objects_ if o.support == 1)
    assert lone.members == ((1, 3),)
    assert lone.agreement == 1.0
    assert iou(lone.mask, rasterize_polygon(extra, H, W)) == 1.0
    # Each worker contributes at most one outline per object, and every outline is used.
    all_members = [m for o in model.objects_ for m in o.members]
    assert len(all_members) == len(set(all_members)) == sum(len(w) for w in outlines)
    for o in model.objects_:
        assert len({w for w, _ in o.members}) == o.support
    kept = OutlineConsensus(min_support=2).fit(outlines, (H, W))
    assert sorted(o.support for o in kept.objects_) == [2, 3, 3]
    assert len(kept.clusters_) == 4


def test_worker_order_does_not_change_the_objects() -> None:
    rng = np.random.default_rng(8)
    outlines = _workers(rng)
    a = OutlineConsensus().fit(outlines, (H, W))
    b = OutlineConsensus().fit(outlines[::-1], (H, W))
    masks_a = sorted(o.mask.sum() for o in a.objects_)
    masks_b = sorted(o.mask.sum() for o in b.objects_)
    assert masks_a == masks_b


def test_weights_decide_the_pixel_vote() -> None:
    rng = np.random.default_rng(4)
    truth = TRUTH["mug"]
    outlines = [[_noisy(rng, truth, 1.0)], [truth * 1.0 + (12, 0)], [truth * 1.0 + (14, 2)]]
    equal = OutlineConsensus().fit(outlines, (H, W)).objects_[0]
    trusted = OutlineConsensus().fit(outlines, (H, W), sample_weight=[3, 1, 1]).objects_[0]
    first = rasterize_polygon(outlines[0][0], H, W)
    assert np.array_equal(trusted.mask, first)  # 3 of 5 weight: worker 0 alone is a majority
    assert iou(equal.mask, first) < 0.95  # unweighted, the two shifted outlines win
    with pytest.raises(ValueError):
        OutlineConsensus().fit(outlines, (H, W), sample_weight=[1, 1])


def test_names_masks_and_disjoint_outlines() -> None:
    rng = np.random.default_rng(9)
    outlines = _workers(rng)
    truth_masks = {k: rasterize_polygon(v, H, W) for k, v in TRUTH.items()}
    typed = {"mug": ["Mug", " mug ", "cup"], "box": ["Box"] * 3, "can": ["tin", "can", "TIN"]}
    names = []
    for w, worker in enumerate(outlines):
        row = []
        for poly in worker:  # the workers' orders differ: name each by what it shows
            mask = rasterize_polygon(poly, H, W)
            what = max(truth_masks, key=lambda k: iou(mask, truth_masks[k]))
            row.append(typed[what][w])
        names.append(row)
    model = OutlineConsensus().fit(outlines, (H, W), names=names)
    assert sorted(o.name or "" for o in model.objects_) == ["box", "mug", "tin"]
    masks = [[rasterize_polygon(p, H, W) for p in worker] for worker in outlines]
    from_masks = OutlineConsensus().fit_masks(masks)
    assert sorted(o.area for o in from_masks.objects_) == sorted(o.area for o in model.objects_)
    # Outlines that do not overlap at all never merge.
    apart = OutlineConsensus().fit([[TRUTH["mug"]], [TRUTH["box"]]], (H, W))
    assert [o.support for o in apart.objects_] == [1, 1]


# ------------------------------------------------------------------------ all-done rule


def test_all_done_rule() -> None:
    assert not image_done([])
    assert not image_done([False, False])
    assert image_done([False, True])  # one worker is enough by default
    assert not image_done([True], rule="majority", k=3)
    assert image_done([True, False, True], rule="majority", k=3)
    assert image_done([True, True], rule="majority", k=3)  # already 2 of 3
    assert not image_done([True, True, False, False, True], rule="majority", k=3)  # last 3: 1
    assert image_done([True], rule="majority", k=1)
    with pytest.raises(ValueError):
        image_done([True], rule="most")  # type: ignore[arg-type]
