"""Seed 002's novel-object robot: blur filter on MuJoCo renders, visual hulls, meshing, the
simulated people's answers, grasping in physics and a small pipeline run."""

from __future__ import annotations

import json
import math
import os
import random

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from crowdplatform.quality.geometry import OutlineConsensus, iou, validate_polygon  # noqa: E402
from robots.sim.crowd_geometry import (  # noqa: E402
    grade_answer,
    group_answer,
    outline_answer,
    perceived_grade,
)
from robots.sim.hull import (  # noqa: E402
    Camera,
    Grid,
    hull_settings,
    look_at,
    mesh_occupancy,
    mesh_volume,
    occupancy_iou,
    visual_hull,
    visual_hull_reference,
)
from robots.sim.novel import LIBRARY, NovelObject, Part, Placement  # noqa: E402
from robots.sim.vision import renderer_unavailable_reason  # noqa: E402

needs_renderer = pytest.mark.skipif(
    renderer_unavailable_reason() is not None,
    reason=str(renderer_unavailable_reason()),
)


def ring_cameras(n: int = 8, *, width: int = 160, height: int = 120) -> list[Camera]:
    """Cameras around the origin at two elevations, looking at the object's middle."""
    cams = []
    for k in range(n):
        az = 2 * math.pi * k / n + 0.3
        el = math.radians(35 if k % 2 else 60)
        eye = 0.45 * np.array(
            [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]
        )
        eye[2] += 0.03
        rot = look_at(eye, (0.0, 0.0, 0.03))
        cams.append(Camera(tuple(eye), tuple(map(tuple, rot)), 50.0, width, height))
    return cams


def exact_masks(placement: Placement, cams: list[Camera]) -> list[np.ndarray]:
    """True silhouettes: dense interior points of the shape projected, gaps closed."""
    import cv2

    low, high = placement.bounds(0.0)
    grid = Grid.around(low, high, 0.001)
    pts = grid.centres()
    pts = pts[placement.inside(pts)]
    masks = []
    for cam in cams:
        u, v, front = cam.project(pts)
        mask = np.zeros((cam.height, cam.width), np.uint8)
        ok = front & (u >= 0) & (u < cam.width) & (v >= 0) & (v < cam.height)
        mask[v[ok].astype(int), u[ok].astype(int)] = 1
        masks.append(
            cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)).astype(bool)
        )
    return masks


BOX = Placement(
    NovelObject("box", (Part("box", (0.03, 0.02, 0.04), (0, 0, 0.04)),), (1, 0, 0, 1)),
    0.0,
    0.0,
    0.4,
)
CAN = Placement(LIBRARY[1], 0.0, 0.0, 0.0)


# --- visual hull and meshing ------------------------------------------------------------------


@pytest.mark.parametrize("placement", [BOX, CAN], ids=["box", "can"])
def test_the_visual_hull_of_exact_silhouettes_recovers_the_primitive(placement):
    cams = ring_cameras()
    masks = exact_masks(placement, cams)
    low, high = placement.bounds(0.02)
    grid = Grid.around(low, high, 0.003)
    occupancy = visual_hull(masks, cams, grid)
    score = occupancy_iou(occupancy, grid, placement.inside, (low, high))
    assert score > 0.75
    # the hull contains (almost) all of the object: it is carved from the outside
    probe = grid.centres()[placement.inside(grid.centres())]
    from robots.sim.hull import occupancy_lookup

    assert occupancy_lookup(occupancy, grid, probe).mean() > 0.97


def test_more_erosion_and_more_agreement_only_remove_voxels():
    cams = ring_cameras()
    masks = exact_masks(CAN, cams)
    # a sloppy view: one mask is cut in half (an occlusion)
    masks[3][:, : masks[3].shape[1] // 2] = False
    low, high = CAN.bounds(0.02)
    grid = Grid.around(low, high, 0.004)
    counts = []
    for erosion in (0, 1, 2, 4):
        occ = visual_hull(masks, cams, grid, erosion=erosion)
        counts.append(occ)
    for fatter, thinner in zip(counts, counts[1:], strict=False):
        assert not (thinner & ~fatter).any() and thinner.sum() < fatter.sum()
    tolerant = visual_hull(masks, cams, grid, agreement=0.8)
    strict = visual_hull(masks, cams, grid, agreement=1.0)
    assert not (strict & ~tolerant).any()
    # the cut view carves the strict hull; the tolerant one keeps the object whole
    truth = CAN.inside
    assert (
        occupancy_iou(tolerant, grid, truth, (low, high))
        > occupancy_iou(strict, grid, truth, (low, high)) + 0.1
    )


def test_the_vectorised_hull_equals_the_per_voxel_reference():
    cams = ring_cameras(6, width=64, height=48)
    masks = exact_masks(BOX, cams)
    low, high = BOX.bounds(0.01)
    grid = Grid.around(low, high, 0.008)
    for erosion, agreement in ((0, 1.0), (1, 0.8)):
        fast = visual_hull(masks, cams, grid, erosion=erosion, agreement=agreement)
        slow = visual_hull_reference(masks, cams, grid, erosion=erosion, agreement=agreement)
        assert fast.any() and np.array_equal(fast, slow)


def test_surface_nets_give_a_closed_outward_mesh_of_the_occupied_volume():
    grid = Grid.around((-0.05,) * 3, (0.05,) * 3, 0.002)
    ball = (np.linalg.norm(grid.centres(), axis=1) < 0.03).reshape(grid.shape)
    mesh = mesh_occupancy(ball, grid)
    assert mesh_volume(mesh) == pytest.approx(4 / 3 * math.pi * 0.03**3, rel=0.03)
    # closed: every edge is shared by exactly two triangles
    edges = np.sort(mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert set(counts.tolist()) == {2}
    assert np.abs(mesh.vertices).max() == pytest.approx(0.03, abs=0.002)


def test_sixteen_settings_of_resolution_erosion_and_agreement():
    for quick in (True, False):
        settings = hull_settings(quick)
        assert len(settings) == 16 and len({s.key for s in settings}) == 16
        assert len({s.voxel for s in settings}) == 2
        assert len({s.erosion for s in settings}) == 4
        assert len({s.agreement for s in settings}) == 2


# --- the simulated people ----------------------------------------------------------------------


def test_good_outlines_are_valid_polygons_whose_consensus_matches_the_object():
    cams = ring_cameras(2, width=320, height=240)
    mask = exact_masks(CAN, cams)[0]
    rng = random.Random(3)
    answers = [outline_answer({0: mask}, "good", rng, width=320, height=240) for _ in range(3)]
    for answer in answers:
        (polygon,) = answer["polygons"]
        validate_polygon(polygon["points"], 320, 240)
        assert answer["all_done"] is True
    model = OutlineConsensus(min_support=2).fit(
        [[p["points"] for p in a["polygons"]] for a in answers], (240, 320)
    )
    (obj,) = model.objects_
    assert iou(obj.mask, mask) > 0.8
    spam = outline_answer({0: mask}, "bad", rng, width=320, height=240)
    assert (
        iou(
            OutlineConsensus().fit([[spam["polygons"][0]["points"]]], (240, 320)).objects_[0].mask,
            mask,
        )
        < 0.5
    )


def test_grouping_and_grading_answers_follow_the_truth_by_skill():
    rng = random.Random(5)
    crops = [(f"c{i}", i % 3) for i in range(12)]
    good = group_answer(crops, "good", rng)
    assert sorted(sorted(b) for b in good["bins"]) == sorted(
        sorted(f"c{i}" for i in range(12) if i % 3 == k) for k in range(3)
    )
    minor = group_answer(crops, "minor", rng)
    assert sorted(c for b in minor["bins"] for c in b) == sorted(c for c, _ in crops)
    assert minor["bins"] != good["bins"]
    items = [("a", 0.85), ("b", 0.6), ("c", 0.3), ("d", 0.1)]
    careful = [grade_answer(items, "good", rng)["grades"] for _ in range(30)]
    means = {k: np.mean([g[k] for g in careful]) for k, _ in items}
    assert means["a"] > means["b"] > means["c"] >= means["d"]
    assert perceived_grade(0.85) == 10 and perceived_grade(0.2) == 1


# --- grasping in physics -----------------------------------------------------------------------


def _model_points(placement: Placement, scale_xy: float = 1.0) -> np.ndarray:
    low, high = placement.bounds(0.01)
    grid = Grid.around(low, high, 0.003)
    occ = placement.inside(grid.centres()).reshape(grid.shape)
    points = mesh_occupancy(occ, grid).vertices
    centre = np.array([placement.x, placement.y, 0.0])
    points[:, :2] = centre[:2] + scale_xy * (points[:, :2] - centre[:2])
    return points


def test_an_exact_model_is_grasped_lifted_and_dropped_in_the_bin_flawlessly():
    from robots.sim.novel_grasp import grasp_run

    placement = Placement(LIBRARY[0], 0.05, -0.02, 0.3)
    outcome = grasp_run(
        placement.obj, _model_points(placement), placement, np.random.default_rng(2)
    )
    assert outcome.completed and outcome.flawless, outcome.reasons
    assert abs(outcome.width_error) < 0.006


def test_a_model_too_thin_for_the_object_brings_a_finger_down_on_it():
    from robots.sim.novel_grasp import grasp_run

    placement = Placement(LIBRARY[0], 0.05, -0.02, 0.3)
    thin = _model_points(placement, scale_xy=0.35)
    outcome = grasp_run(placement.obj, thin, placement, np.random.default_rng(2))
    assert not outcome.flawless
    assert "a finger hit the object on the way down" in outcome.reasons
    assert outcome.width_error < -0.02


def test_no_model_means_no_grasp():
    from robots.sim.novel_grasp import grasp_run

    placement = Placement(LIBRARY[1], 0.0, 0.0, 0.0)
    outcome = grasp_run(placement.obj, None, placement, np.random.default_rng(0))
    assert not outcome.planned and not outcome.completed


# --- MuJoCo renders: blur filter and the pipeline -----------------------------------------------


@needs_renderer
def test_the_blur_filter_drops_frames_smeared_by_camera_motion_and_keeps_sharp_ones():
    from robots.sim.novel import CaptureConfig, NovelScene, blur_filter, capture, place_objects

    rng = np.random.default_rng(4)
    placements = place_objects(LIBRARY[:3], rng)
    config = CaptureConfig.quick()
    with NovelScene(placements, config.width, config.height) as scene:
        frames = capture(scene, config, rng)
    assert len(frames) == config.bases * config.views * config.burst
    blurred = [f for f in frames if f.blur > 0]
    assert len(blurred) == 2 * len(frames) // 3 and min(f.blur for f in blurred) >= 2
    kept = blur_filter(frames, burst=config.burst)
    assert kept and all(f.blur == 0 for f in kept)
    assert len(kept) == config.bases * config.views  # every view keeps its sharp frame
    sharp_energy = min(f.energy for f in kept)
    assert all(f.energy < sharp_energy or f.kept for f in blurred)
    # every object is visible in most kept frames (what the outline HITs show)
    for obj in range(3):
        assert sum(obj in f.truth for f in kept) >= len(kept) - 1


@needs_renderer
@pytest.mark.slow
def test_a_small_in_process_run_makes_clusters_graded_candidates_and_grasps(tmp_path):
    from robots.scenarios.novel_objects import PAPER, grasp_experiment

    report = grasp_experiment(seed=1, quick=True, out_dir=tmp_path)
    json.dumps(report)  # JSON-ready as it is (reproduce and run_scenario write it)
    assert report["blur_filter"]["blurred_kept"] == 0
    assert report["group"]["clusters"] >= 2
    assert all(size >= 5 for size in report["group"]["sizes"])
    graded = [o for o in report["models"] if o.get("model")]
    assert len(graded) >= 2
    for entry in graded:
        assert len(entry["candidates"]) == 16
        assert 1 <= entry["grade"] <= 10
        assert entry["model_quality"] <= entry["best_possible"]
    assert report["ours"]["runs"] == sum(2 for o in graded if not o["unusable"])
    assert len(report["grasp_runs"]) == report["ours"]["runs"]
    assert {"completed", "flawless", "reasons"} <= set(report["grasp_runs"][0])
    assert report["paper"] == PAPER
    assert report["look_alike_turntables"] == 0  # graders can tell every model apart
    for name in ("capture.png", "masks.png", "candidates.png", "grasp.png"):
        assert (tmp_path / name).stat().st_size > 1000


@needs_renderer
def test_a_turntable_shows_the_model_from_all_around():
    from robots.sim.novel import Turntable

    placement = Placement(LIBRARY[0], 0.05, 0.02, 0.3)  # a box: its outline turns
    low, high = placement.bounds(0.01)
    grid = Grid.around(low, high, 0.004)
    mesh = mesh_occupancy(placement.inside(grid.centres()).reshape(grid.shape), grid)
    table = Turntable([mesh, mesh], (0.85, 0.35, 0.2, 1), size=64)
    try:
        frames = table.frames(1, 4)
    finally:
        table.close()
    shares = []
    for frame in frames:
        red = (frame[..., 0].astype(int) - frame[..., 2].astype(int)) > 60
        shares.append(red.mean())
    assert all(0.05 < s < 0.8 for s in shares), shares  # the model fills part of every frame
    assert len({round(s, 3) for s in shares}) > 1  # seen from different sides


def test_group_hits_show_every_crop_twice_and_grade_sets_every_model_three_times():
    from collections import Counter

    from robots.scenarios.novel_objects import GradeItem, grade_sets, group_hits

    rng = random.Random(0)
    ids = [f"c{i}" for i in range(47)]
    hits = group_hits(ids, 20, rng)
    assert all(2 <= len(h) <= 20 and len(set(h)) == len(h) for h in hits)
    assert set(Counter(c for h in hits for c in h).values()) == {2}
    assert group_hits(ids[:12], 20, rng) == [ids[:12]]  # one HIT holds them all
    items = [GradeItem(f"o{g}:m{k}", f"o{g}", []) for g in range(2) for k in range(16)]
    sets = grade_sets(items, rng)
    assert len(sets) == 2 * 12 and all(len(s) == 4 for s in sets)
    assert all(len({it.group for it in s}) == 1 for s in sets)  # within one object
    assert set(Counter(it.id for s in sets for it in s).values()) == {3}
