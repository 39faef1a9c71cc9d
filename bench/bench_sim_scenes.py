"""Benchmark: the bottle-sorter and stiffness-gripper scenes through the robot code
against a bare ``mujoco.mj_step`` loop on the same models, in the same run.

Run ``MUJOCO_GL=egl python bench/bench_sim_scenes.py``. Prints, per scene:

* physics steps per second of a bare ``mj_step`` loop (MuJoCo's ``testspeed``-style
  loop) and of the robot's own actions (bottle picks and drops; grips and lifts), and
  their ratio (the overhead of the robot code; the gripper freezes the objects it is not
  gripping, so its ratio is also shown against a bare loop with the same objects
  frozen);
* renders per second of the scene's camera against a bare ``mujoco.Renderer`` loop;
* wall time per 100 robot actions.

Not a timed test; takes well under a minute.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import mujoco  # noqa: E402

from robots.sim.bottles import BottleSorter, Detector, make_bottle_scene  # noqa: E402
from robots.sim.gripper import STIFFNESS, StiffnessGripper, make_gripper_scene  # noqa: E402
from robots.sim.vision import renderer_unavailable_reason  # noqa: E402


def bare_steps_per_second(model: mujoco.MjModel, n_steps: int) -> float:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    start = time.perf_counter()
    for _ in range(n_steps):
        mujoco.mj_step(model, data)
    return n_steps / (time.perf_counter() - start)


def bare_renders_per_second(model: mujoco.MjModel, size: tuple[int, int], n: int) -> float:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, *size) as renderer:
        renderer.update_scene(data)
        renderer.render()
        start = time.perf_counter()
        for _ in range(n):
            renderer.update_scene(data)
            renderer.render()
        return n / (time.perf_counter() - start)


def line(name: str, value: float, peer: float, unit: str) -> None:
    print(
        f"  {name:<44} {value:>10.0f} {unit}   bare {peer:>10.0f} {unit}   ratio {value / peer:.2f}"
    )


def bench_bottles(can_render: bool) -> None:
    n_bottles = 12
    scene = make_bottle_scene(n_bottles, random_state=0)
    bare = bare_steps_per_second(scene.model, 20_000)
    sorter = BottleSorter(scene, Detector(random_state=0))  # guess mode: no waiting
    start = time.perf_counter()
    report = sorter.run()
    wall = time.perf_counter() - start
    steps = round(scene.data.time / scene.model.opt.timestep)
    print(
        f"bottle sorter: {n_bottles} bottles, {scene.model.nbody} bodies, accuracy {report.accuracy:.2f}"
    )
    line("steps/s while picking and dropping", steps / wall, bare, "steps/s")
    print(
        f"  wall time per 100 picks: {100 * wall / report.actions:.2f} s "
        f"({steps / report.actions:.0f} steps, {scene.data.time / report.actions:.1f} sim s each)"
    )
    if can_render:
        n = 60
        start = time.perf_counter()
        for k in range(n):  # alternately the whole table and one bottle, zoomed
            bottle = scene.bottles[k % len(scene.bottles)]
            scene.render(lookat=scene.position(bottle) if k % 2 else None)
        renders = n / (time.perf_counter() - start)
        line(
            f"renders/s at {scene.render_size[1]}x{scene.render_size[0]}",
            renders,
            bare_renders_per_second(scene.model, scene.render_size, n),
            "frames/s",
        )
    scene.close()


def bench_gripper(can_render: bool) -> None:
    scene = make_gripper_scene(list(STIFFNESS) * 3)
    bare = bare_steps_per_second(scene.model, 5_000)
    with scene.isolated(scene.objects[0]):
        bare_isolated = bare_steps_per_second(scene.model, 5_000)
    gripper = StiffnessGripper(scene)
    grips = 0
    steps = 0
    start = time.perf_counter()
    for _ in range(2):
        for obj in scene.objects:
            for label in STIFFNESS:
                outcome = gripper.grip(obj, label)
                steps += round(outcome.duration / scene.model.opt.timestep)
                grips += 1
    wall = time.perf_counter() - start
    print(f"stiffness gripper: {len(scene.objects)} objects, {grips} grips")
    line("steps/s while gripping (others frozen)", steps / wall, bare, "steps/s")
    line("  ... against a bare loop, others frozen", steps / wall, bare_isolated, "steps/s")
    print(
        f"  wall time per 100 grips: {100 * wall / grips:.2f} s "
        f"({steps / grips:.0f} steps, {outcome.duration:.1f} sim s each)"
    )
    if can_render:
        n = 60
        start = time.perf_counter()
        for k in range(n):
            scene.render(scene.objects[k % len(scene.objects)])
        renders = n / (time.perf_counter() - start)
        line(
            f"renders/s at {scene.render_size[1]}x{scene.render_size[0]}",
            renders,
            bare_renders_per_second(scene.model, scene.render_size, n),
            "frames/s",
        )
    scene.close()


def main() -> None:
    reason = renderer_unavailable_reason()
    if reason:
        print(f"(renders skipped: {reason})")
    print(f"MuJoCo {mujoco.__version__}, MUJOCO_GL={os.environ.get('MUJOCO_GL')}")
    bench_bottles(reason is None)
    bench_gripper(reason is None)


if __name__ == "__main__":
    main()
