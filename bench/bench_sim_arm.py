"""Benchmark of the simulated block-building arm (not a test).

    MUJOCO_GL=egl python bench/bench_sim_arm.py [--placements 100] [--renders 40]

1. Physics steps per second through the robot code (``BlockArm.build``: motion planning,
   stall checks, settling, bookkeeping) against a bare ``mujoco.mj_step`` loop that
   replays exactly the same physics on the same model in the same run: the gripper
   targets, grasp switches and hand-offs recorded from the robot run are written into
   ``MjData`` and stepped, nothing else (the final states are checked to be equal). The
   ratio is the robot code's overhead.
2. MuJoCo's own ``testspeed``-style loop (``mj_step`` on the scene at rest, all 60 blocks
   in the rack) with sleeping on and off, for scale.
3. Renders per second of ``BlockArm.render`` against a bare ``mujoco.Renderer``
   ``update_scene`` + ``render`` loop on the same model and image size.
4. Wall time per 100 robot actions (block placements).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repository root

from robots.sim.arm import BlockArm, scene_xml  # noqa: E402


class RecordingArm(BlockArm):
    """A BlockArm that logs what it writes into MjData before every batch of steps."""

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.log: list[tuple[Any, ...]] = []
        self._last_qpos = np.array(self.data.qpos)
        self.log.append(("reset", None))

    def _step(self, n: int) -> None:
        d = self.data
        moved = None
        if not np.array_equal(d.qpos, self._last_qpos):
            moved = (d.qpos.copy(), d.qvel.copy(), d.tree_asleep.copy())
        self.log.append(
            ("step", n, d.mocap_pos.copy(), d.mocap_quat.copy(), d.eq_active.copy(), moved)
        )
        super()._step(n)
        self._last_qpos = np.array(d.qpos)


def random_models(rng: np.random.Generator, n: int, blocks: int) -> list[np.ndarray]:
    """Compact random models of ``blocks`` blocks (grown cell by cell from the centre)."""
    out = []
    for _ in range(n):
        cells = {40}
        while len(cells) < blocks:
            r, c = divmod(int(rng.choice(sorted(cells))), 9)
            dr, dc = [(0, 1), (0, -1), (1, 0), (-1, 0)][int(rng.integers(4))]
            if 0 <= r + dr < 9 and 0 <= c + dc < 9:
                cells.add((r + dr) * 9 + c + dc)
        g = np.zeros(81, dtype=np.int64)
        idx = np.array(sorted(cells))
        g[idx] = np.resize(np.arange(1, 5), len(idx))  # colours in turn: <= 15 each
        out.append(g)
    return out


def replay(model: mujoco.MjModel, logs: list[list[tuple[Any, ...]]]) -> tuple[int, np.ndarray]:
    """The bare loop: write the recorded inputs, step. Returns (steps, final qpos)."""
    data = mujoco.MjData(model)
    steps = 0
    for log in logs:
        for entry in log:
            if entry[0] == "reset":
                mujoco.mj_resetData(model, data)
                data.eq_active[:] = 0
                mujoco.mj_forward(model, data)
                continue
            _, n, mpos, mquat, eq, moved = entry
            if moved is not None:  # a hand-off: the block was put on the dispenser by hand
                data.qpos[:], data.qvel[:], data.tree_asleep[:] = moved
                mujoco.mj_forward(model, data)
            data.mocap_pos[:] = mpos
            data.mocap_quat[:] = mquat
            data.eq_active[:] = eq
            mujoco.mj_step(model, data, nstep=n)
            steps += n
    return steps, np.array(data.qpos)


def testspeed(sleep: bool, nstep: int) -> float:
    """Steps per second of mj_step on the scene at rest (MuJoCo's testspeed loop)."""
    model = mujoco.MjModel.from_xml_string(scene_xml(sleep=sleep))
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=100)
    start = time.perf_counter()
    mujoco.mj_step(model, data, nstep=nstep)
    return nstep / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--placements", type=int, default=100, help="robot actions to time")
    parser.add_argument("--blocks", type=int, default=25, help="blocks per model")
    parser.add_argument(
        "--renders", type=int, default=20, help="renders per timing round (3 rounds)"
    )
    parser.add_argument("--rounds", type=int, default=2, help="timing rounds (best is kept)")
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    n_models = max(1, -(-args.placements // args.blocks))
    models = random_models(rng, n_models, args.blocks)

    recorder = RecordingArm(seed=0)  # records the inputs once (untimed: logging costs)
    logs = []
    for k, grid in enumerate(models):
        recorder.build(grid, seed=k)
        logs.append(recorder.log)

    arm = BlockArm(seed=0)
    best: dict[str, tuple[float, float]] = {}
    for _ in range(args.rounds):  # interleaved, best of rounds: the machine is shared
        steps0 = arm.steps
        wall0, cpu0 = time.perf_counter(), time.process_time()
        reports = [arm.build(grid, seed=k) for k, grid in enumerate(models)]
        robot = (time.perf_counter() - wall0, time.process_time() - cpu0)
        robot_steps = arm.steps - steps0
        wall0, cpu0 = time.perf_counter(), time.process_time()
        bare_steps, final_bare = replay(arm.model, logs)
        bare = (time.perf_counter() - wall0, time.process_time() - cpu0)
        for key, value in (("robot", robot), ("bare", bare)):
            best[key] = min(best.get(key, value), value, key=lambda v: v[1])
    placed = sum(r.n_blocks for r in reports)
    failures = sum(not r.success for r in reports)
    sim_s = sum(r.sim_time for r in reports)
    same = bool(np.allclose(arm.data.qpos, final_bare, atol=1e-9)) and bare_steps == robot_steps
    (robot_wall, robot_cpu), (_, bare_cpu) = best["robot"], best["bare"]
    print(
        f"robot: {n_models} models of {args.blocks} blocks, {placed} placements "
        f"({failures} models failed), {robot_steps} physics steps "
        f"({robot_steps / placed:.0f} per placement); best of {args.rounds} rounds, CPU time"
    )
    print(f"steps/s through BlockArm.build:  {robot_steps / robot_cpu:12.0f}")
    print(
        f"steps/s bare mj_step replay:     {bare_steps / bare_cpu:12.0f}  "
        f"(same steps and final state: {same})"
    )
    print(f"robot code overhead:             {robot_cpu / bare_cpu:12.2f}x the bare loop's time")
    print(
        f"wall time per 100 placements:    {100 * robot_wall / placed:12.2f} s  "
        f"(simulated time {100 * sim_s / placed:.0f} s)"
    )
    for sleep in (True, False):
        print(
            f"testspeed, scene at rest, sleep={'on ' if sleep else 'off'}: "
            f"{testspeed(sleep, 2000):12.0f} steps/s"
        )

    try:
        arm.render(args.width, args.height)
    except Exception as exc:  # no OpenGL here
        print(f"renders: skipped, no offscreen OpenGL ({type(exc).__name__}: {exc})")
        return
    renderer = mujoco.Renderer(arm.model, args.height, args.width)

    def bare_render() -> None:
        renderer.update_scene(arm.data, camera="overview")
        renderer.render()

    def rate(fn: Any) -> float:
        start = time.process_time()
        for _ in range(args.renders):
            fn()
        return args.renders / (time.process_time() - start)

    bare_render()
    rounds = [
        (rate(lambda: arm.render(args.width, args.height)), rate(bare_render)) for _ in range(3)
    ]
    arm_rps = max(r[0] for r in rounds)
    bare_rps = max(r[1] for r in rounds)
    renderer.close()
    arm.close()
    print(
        f"renders per CPU second {args.width}x{args.height}: BlockArm.render {arm_rps:8.1f}, "
        f"bare mujoco.Renderer {bare_rps:8.1f} (ratio {bare_rps / arm_rps:.2f})"
    )


if __name__ == "__main__":
    main()
