"""Benchmark: the novel-object robot (seed 002) against its peers, in the same run.

Run ``MUJOCO_GL=egl python bench/bench_novel.py``. Prints:

* **grasp scene physics**: steps per second of whole grasp runs (the robot's motion
  planning, finger control and contact bookkeeping included) against a bare
  ``mujoco.mj_step`` loop on the same compiled model (MuJoCo's ``testspeed``-style loop);
* **capture**: views per second of the capture (camera pose, a colour and a segmentation
  render, the masks per object, the motion blur of the burst's other frames) against a bare
  ``mujoco.Renderer`` loop doing a colour and a segmentation render at the same camera
  poses, on the same model and size;
* **turntable renders**: frames per second of candidate turntables against a bare render
  loop on the same model;
* **visual hull**: the vectorised :func:`robots.sim.hull.visual_hull` against the
  straightforward per-voxel Python loop :func:`robots.sim.hull.visual_hull_reference` on the
  same masks, cameras and grid (and a check that they agree);
* wall time per 100 robot actions (a grasp run is one action).

Not a timed test; takes about a minute.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from robots.sim.hull import Grid, mesh_occupancy, visual_hull, visual_hull_reference  # noqa: E402
from robots.sim.novel import (  # noqa: E402
    LIBRARY,
    CaptureConfig,
    NovelScene,
    Placement,
    Turntable,
    blur_filter,
    candidate_models,
    capture,
    place_objects,
)
from robots.sim.novel_grasp import (  # noqa: E402
    GraspScene,
    grasp_run,
    model_to_scene,
    plan_grasp,
    recognised,
)
from robots.sim.vision import renderer_unavailable_reason  # noqa: E402


def bare_steps_per_second(model: mujoco.MjModel, n_steps: int) -> float:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    start = time.perf_counter()
    for _ in range(n_steps):
        mujoco.mj_step(model, data)
    return n_steps / (time.perf_counter() - start)


def bare_renders_per_second(model: mujoco.MjModel, height: int, width: int, n: int) -> float:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, height, width) as renderer:
        renderer.update_scene(data, camera=0)
        renderer.render()
        start = time.perf_counter()
        for _ in range(n):
            renderer.update_scene(data, camera=0)
            renderer.render()
        return n / (time.perf_counter() - start)


def bare_posed_renders_per_second(
    model, cameras, height: int, width: int, rounds: int = 3
) -> float:
    """Views per second: a colour and a segmentation render of each camera pose, the
    camera posed with plain MuJoCo calls."""
    data = mujoco.MjData(model)
    with mujoco.Renderer(model, height, width) as renderer:
        for segmentation in (False, True):  # warm-up: textures and shadow maps
            if segmentation:
                renderer.enable_segmentation_rendering()
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=0)
            renderer.render()
        renderer.disable_segmentation_rendering()
        start, n = time.perf_counter(), 0
        for _ in range(rounds):
            for camera in cameras:
                quat = np.zeros(4)
                mujoco.mju_mat2Quat(quat, np.asarray(camera.rotation, np.float64).ravel())
                data.mocap_pos[0], data.mocap_quat[0] = camera.position, quat
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera=0)
                renderer.render()
                renderer.enable_segmentation_rendering()
                renderer.update_scene(data, camera=0)
                renderer.render()
                renderer.disable_segmentation_rendering()
                n += 1
        return n / (time.perf_counter() - start)


def line(name: str, value: float, peer: float, unit: str, peer_name: str = "bare") -> None:
    print(
        f"  {name:<40} {value:>10.1f} {unit}   {peer_name} {peer:>10.1f} {unit}"
        f"   ratio {value / peer:.3f}"
    )


def exact_model(placement: Placement) -> np.ndarray:
    low, high = placement.bounds(0.01)
    grid = Grid.around(low, high, 0.003)
    occupancy = placement.inside(grid.centres()).reshape(grid.shape)
    return mesh_occupancy(occupancy, grid).vertices


def main() -> None:
    rng = np.random.default_rng(0)
    print("Grasp scene physics (steps/s)")
    runs, steps, seconds = 0, 0, 0.0
    for obj in LIBRARY[:3]:
        placement = Placement(obj, 0.0, 0.0, 0.3)
        points = exact_model(placement)
        for _ in range(2):
            scene = GraspScene(placement)
            start = time.perf_counter()
            grasp = plan_grasp(model_to_scene(points, placement, recognised(placement, rng)))
            scene.run(grasp)
            seconds += time.perf_counter() - start
            steps += scene.steps
            runs += 1
    model = GraspScene(Placement(LIBRARY[0], 0.0, 0.0, 0.3)).model
    line("grasp runs (robot code)", steps / seconds, bare_steps_per_second(model, 20000), "steps/s")
    print(f"  {runs} grasp runs: {seconds / runs * 100:.1f} s per 100 robot actions")
    # grasp_run also compiles the scene and plans: the full cost of one action
    start = time.perf_counter()
    for obj in LIBRARY[:3]:
        placement = Placement(obj, 0.0, 0.0, 0.3)
        grasp_run(obj, exact_model(placement), placement, rng)
    per_action = (time.perf_counter() - start) / 3
    print(f"  grasp_run (compile + plan + run): {per_action * 100:.1f} s per 100 robot actions")

    reason = renderer_unavailable_reason()
    if reason is not None:
        print(f"Renders skipped: {reason}")
    else:
        print("Capture renders (frames/s)")
        config = CaptureConfig.quick()
        placements = place_objects(LIBRARY[:3], np.random.default_rng(1))
        with NovelScene(placements, config.width, config.height) as scene:
            capture(scene, config, np.random.default_rng(1))  # warm-up
            before = scene.renders
            start = time.perf_counter()
            frames = capture(scene, config, np.random.default_rng(2))
            took = time.perf_counter() - start
            renders = scene.renders - before
            views = [f.camera for f in frames[:: config.burst]]
            peer = bare_posed_renders_per_second(scene.model, views, config.height, config.width)
        line("capture (colour + segmentation + masks)", renders / 2 / took, peer, "views/s")
        print(
            f"  {len(frames)} frames from {renders} renders: a burst's smeared frames are the "
            "sharp render blurred along the camera's motion"
        )
        kept = blur_filter(frames, burst=config.burst)
        masks = [f.truth.get(0) for f in kept]
        views = [(m, f.camera) for m, f in zip(masks, kept, strict=True) if m is not None]
        cands = candidate_models([m for m, _ in views], [c for _, c in views], quick=True)
        table = Turntable([c.mesh for c in cands], (0.7, 0.4, 0.3, 1.0), size=64)
        table.frames(0, 2)
        start = time.perf_counter()
        for k in range(len(cands)):
            table.frames(k, 4)
        took = time.perf_counter() - start
        peer = bare_renders_per_second(table.model, 64, 64, 60)
        line("turntable (16 candidates x 4 frames)", 4 * len(cands) / took, peer, "frames/s")
        table.close()

    print("Visual hull (voxels/s)")
    placement = Placement(LIBRARY[1], 0.0, 0.0, 0.0)
    cameras = ring_cameras(8)
    masks = exact_masks(placement, cameras)
    low, high = placement.bounds(0.02)
    grid = Grid.around(low, high, 0.004)
    voxels = int(np.prod(grid.shape))
    start = time.perf_counter()
    for _ in range(20):
        fast = visual_hull(masks, cameras, grid, erosion=1, agreement=0.8)
    fast_rate = 20 * voxels / (time.perf_counter() - start)
    start = time.perf_counter()
    slow = visual_hull_reference(masks, cameras, grid, erosion=1, agreement=0.8)
    slow_rate = voxels / (time.perf_counter() - start)
    agree = "same occupancy" if np.array_equal(fast, slow) else "OCCUPANCY DIFFERS"
    print(f"  grid {grid.shape} = {voxels} voxels, 8 views ({agree})")
    line("visual_hull (numpy)", fast_rate, slow_rate, "voxels/s", "per-voxel Python")


def ring_cameras(n: int):
    from robots.sim.hull import Camera, look_at

    out = []
    for k in range(n):
        az = 2 * np.pi * k / n + 0.3
        el = np.radians(35 if k % 2 else 60)
        eye = 0.45 * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        rotation = look_at(eye, (0.0, 0.0, 0.03))
        out.append(Camera(tuple(eye), tuple(map(tuple, rotation)), 50.0, 320, 240))
    return out


def exact_masks(placement: Placement, cameras) -> list[np.ndarray]:
    """Silhouettes from dense interior points of the true shape (no renderer needed)."""
    import cv2

    grid = Grid.around(*placement.bounds(0.0), 0.001)
    points = grid.centres()
    points = points[placement.inside(points)]
    masks = []
    for camera in cameras:
        u, v, front = camera.project(points)
        mask = np.zeros((camera.height, camera.width), np.uint8)
        ok = front & (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
        mask[v[ok].astype(int), u[ok].astype(int)] = 1
        masks.append(cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)) > 0)
    return masks


if __name__ == "__main__":
    main()
