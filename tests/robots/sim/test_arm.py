"""The simulated block-building arm (seed 000's Gambit): noise, knocks, builds, renders."""

import json
import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering (before mujoco is imported)
try:
    import mujoco  # noqa: F401
except Exception as exc:  # not installed, or MUJOCO_GL names a backend this machine lacks
    pytest.skip(f"mujoco unavailable: {type(exc).__name__}: {exc}", allow_module_level=True)

from robots.sim.arm import (  # noqa: E402
    CELL,
    BlockArm,
    NoiseModel,
    build_order,
    cell_centre,
)

SEEDS = range(8)


@pytest.fixture(scope="module")
def arm():
    """A small arm (two blocks of each colour in the rack) shared by the tests."""
    robot = BlockArm(seed=0, supply=2)
    yield robot
    robot.close()


def test_cells_map_onto_the_table_row_major_far_row_first():
    assert cell_centre(40) == (0.0, 0.0)
    assert cell_centre(0) == pytest.approx((-4 * CELL, 4 * CELL))
    assert cell_centre(80) == pytest.approx((4 * CELL, -4 * CELL))
    grid = np.zeros(81, dtype=int)
    grid[[75, 3, 40, 5]] = 1
    assert build_order(grid) == [3, 5, 40, 75]


def test_noise_grows_from_the_centre_to_the_boundary():
    noise = NoiseModel()
    centre, _ = noise.sigmas(cell_centre(40))
    ring3, _ = noise.sigmas(cell_centre(10))
    edge, yaw = noise.sigmas(cell_centre(0))
    assert centre == pytest.approx(noise.sigma_centre)
    assert edge == pytest.approx(noise.sigma_edge)
    assert centre < ring3 < edge and yaw > 0


def test_placements_near_the_boundary_land_further_from_their_cell(arm):
    errors = {}
    for cell in (40, 0, 80):
        errors[cell] = []
        for seed in SEEDS:
            arm.reset(seed=seed)
            errors[cell].append(arm.place(cell, 1).placement_error)
    centre = np.mean(errors[40])
    assert np.mean(errors[0]) > 2 * centre
    assert np.mean(errors[80]) > 2 * centre
    assert centre < 0.003  # the centre is precise: a few millimetres at most


def knock(arm, first, second, seed):
    """How far the block in ``first`` moves while a block is placed in ``second``."""
    arm.reset(seed=seed)
    standing = arm.place(first, 1)
    arm.place(second, 2)
    arm.evaluate()
    return np.hypot(
        standing.final_xy[0] - standing.placed_xy[0], standing.final_xy[1] - standing.placed_xy[1]
    )


def test_abutting_placements_knock_their_neighbour_isolated_ones_do_not(arm):
    # the block in cell 30 gets a neighbour either right next to it (31) or one cell apart (32)
    abutting = [knock(arm, 30, 31, seed) for seed in SEEDS]
    isolated = [knock(arm, 30, 32, seed) for seed in SEEDS]
    assert max(isolated) < 2e-4
    assert np.mean(abutting) > 5e-4
    assert sum(k > 2e-4 for k in abutting) >= 3


def test_a_small_model_is_built_reported_and_read_back(arm):
    grid = np.zeros((9, 9), dtype=int)
    grid[3, 4] = 1  # red head
    grid[4, 3:6] = (2, 3, 2)  # yellow arms around a green body
    report = arm.build(grid, seed=1)
    assert report.n_blocks == 4
    assert [b.cell for b in report.blocks] == [31, 39, 40, 41]
    assert [b.colour for b in report.blocks] == [1, 2, 3, 2]
    assert report.success and report.n_success == 4
    assert report.grid_matches
    np.testing.assert_array_equal(arm.grid_from_state(), grid.reshape(-1))
    assert report.max_displacement <= arm.tolerance
    assert report.sim_time > 0 and report.wall_time > 0
    for block in report.blocks:
        assert block.upright and block.time > 0
        assert np.hypot(*np.subtract(block.final_xy, block.target_xy)) == pytest.approx(
            block.displacement
        )
    data = json.loads(json.dumps(report.to_dict()))
    assert data["n_blocks"] == 4 and len(data["blocks"]) == 4
    assert data["blocks"][0]["target_xy"] == list(cell_centre(31))


def test_a_toppled_block_fails_the_model(arm):
    arm.reset(seed=0)
    arm.place(40, 1)
    i = arm.placed[40]
    q = arm.model.jnt_qposadr[arm.model.body_jntadr[arm._block_body[i]]]
    # knock it over by hand: lying on its side in its cell
    arm.data.qpos[q : q + 7] = (0.0, 0.0, CELL / 2, np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0)
    arm._wake(i)
    arm._settle()
    (result,) = arm.evaluate()
    assert not result.upright and not result.success
    assert result.tilt_deg == pytest.approx(90, abs=2)


def test_builds_are_reproducible_with_a_seed(arm):
    grid = np.zeros(81, dtype=int)
    grid[[0, 1]] = (4, 4)
    first = arm.build(grid, seed=3).to_dict()
    second = arm.build(grid, seed=3).to_dict()
    assert [b["final_xy"] for b in first["blocks"]] == [b["final_xy"] for b in second["blocks"]]


def test_grids_the_rack_cannot_supply_are_refused(arm):
    grid = np.zeros(81, dtype=int)
    grid[:3] = 1  # three red blocks, the small rack holds two
    with pytest.raises(ValueError, match="rack"):
        arm.build(grid)
    with pytest.raises(ValueError):
        arm.build(np.full(81, 7))


@pytest.fixture(scope="module")
def renderer_available(arm):
    try:
        arm.render(32, 24)
    except Exception as exc:  # no OpenGL (EGL/OSMesa) on this machine
        pytest.skip(f"no offscreen OpenGL renderer: {type(exc).__name__}: {exc}")


def pixel(arm, xyz, width, height, camera="top"):
    """Where a world point appears in an image of the fixed camera (pinhole projection)."""
    cam = arm.model.camera(camera).id
    pos = arm.data.cam_xpos[cam]
    rot = arm.data.cam_xmat[cam].reshape(3, 3)
    p = rot.T @ (np.asarray(xyz) - pos)  # camera frame: x right, y up, looking along -z
    f = (height / 2) / np.tan(np.deg2rad(arm.model.cam_fovy[cam]) / 2)
    return int(round(height / 2 - f * p[1] / -p[2])), int(round(width / 2 + f * p[0] / -p[2]))


def test_render_shows_the_placed_blocks_in_their_colours(arm, renderer_available):
    arm.reset(seed=0)
    w, h = 160, 120
    empty = arm.render(w, h, camera="top")
    arm.place(40, 1)  # red in the centre
    arm.place(42, 4)  # blue two cells to the right
    arm.home()  # the gantry out of the way
    img = arm.render(w, h, camera="top")
    assert img.shape == (h, w, 3) and img.dtype == np.uint8
    overview = arm.render(w, h)
    assert overview.shape == (h, w, 3) and overview.std() > 10

    def patch(image, cell):
        x, y = cell_centre(cell)
        r, c = pixel(arm, (x, y, 0.058), w, h)
        return image[r - 2 : r + 3, c - 2 : c + 3].reshape(-1, 3).astype(int).mean(axis=0)

    red, blue, bare = patch(img, 40), patch(img, 42), patch(img, 44)
    assert red[0] > red[1] + 60 and red[0] > red[2] + 60
    assert blue[2] > blue[0] + 60 and blue[2] > blue[1] + 40
    # before the placements the same spots showed the bare (grey-white) grid
    for before in (patch(empty, 40), patch(empty, 42), bare):
        assert before.max() - before.min() < 40


def test_build_outcomes_feed_the_difficulty_comparison():
    from robots.sim.arm import learned_difficulty_experiment

    report = learned_difficulty_experiment(4, seed=2, test_fraction=0.5)
    json.dumps(report)
    assert report["builds"] == 4 and report["n_test"] == 2
    assert set(report["learned"]) == {"log_loss", "auc"}
    assert report["mean_blocks"] > 0
