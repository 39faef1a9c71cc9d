"""PURE of Django: the stiffness-aware gripper of seed 001 §4.3 acting on people's answers.

A table of objects of soft, medium and hard stiffness (compliant MuJoCo bodies). The
:class:`~robots.sim.gripper.StiffnessGripper` closes with the force of the stiffness
label it has, so a soft object under a hard object's force is crushed and a hard one
under a soft object's force slips out when lifted. The same objects are gripped three
ways and the outcomes counted by label source:

* ``truth`` -- the ground-truth label (what a perfect answer gives);
* ``crowd`` -- the robot does not know the objects: it renders each one from its wrist
  camera, boxes it with OpenCV edges and contours, posts a label request of the platform
  group ``sim-stiffness`` through the SDK with ``on_accept_job={"kind": "grasp_object",
  ...}``; simulated players play the real game over HTTP; when a label is accepted the
  platform creates the robot's ``grasp_object`` job, the robot claims it, grips with the
  force of the answer and reports the outcome on the job (an object with no answer after
  ``max_wait`` is gripped with the middle force: source ``guess``);
* ``guess`` -- a uniformly drawn label (the robot alone).

``glove.png`` plots lifts, crushes and slips per source; ``frame_*.png`` are renders.
"""

from __future__ import annotations

import functools
import random
import time
from typing import Any

import numpy as np

from robots.client import Client
from robots.scenarios._crowd import (
    Crowd,
    JobInbox,
    LockedWorld,
    decode_png,
    game_pace,
    player_logins,
    plt_or_none,
    save_png,
    tile_like,
)
from robots.scenarios.base import ScenarioContext
from robots.sim.crowd import Fact
from robots.sim.gripper import (
    STIFFNESS,
    GripOutcome,
    GripReport,
    StiffnessGripper,
    make_gripper_scene,
)
from robots.sim.vision import encode_png, object_box, pad_box

NAME = "glove"
DESCRIPTION = (
    "Stiffness-aware gripper (seed 001 §4.3): grips with the force of the crowd's stiffness "
    "label, claimed as a grasp_object job; crushes, slips and lifts by label source."
)
GROUP = "sim-stiffness"
JOB_KIND = "grasp_object"
OUTCOMES = ("lifted", "crushed", "slipped")


@functools.lru_cache(maxsize=2)
def ground_truth(per_class: int = 4) -> tuple[tuple[str, bytes, tuple[int, int, int, int]], ...]:
    """Wrist-camera renders of objects of each stiffness with their OpenCV boxes:
    ``(stiffness, png, box)``, the same every time (ground truth and honeypots)."""
    kinds = [kind for kind in STIFFNESS for _ in range(per_class)]
    scene = make_gripper_scene(kinds)
    out = []
    try:
        for obj in scene.objects:
            image = scene.render(obj)
            height, width = image.shape[:2]
            box = object_box(image, prefer="center") or (0, 0, width, height)
            out.append((obj.stiffness, encode_png(image), pad_box(box, 3, width, height)))
    finally:
        scene.close()
    return tuple(out)


def platform_groups(seed: int = 0) -> dict[str, dict[str, Any]]:
    """The platform group this scenario needs (``run_scenario`` creates it once)."""
    return {
        GROUP: {
            "description": "Stiffness of the simulated gripper's objects (run_scenario glove).",
            "attributes": list(STIFFNESS),
            "ground_truth": [(kind, png, list(box)) for kind, png, box in ground_truth()],
        }
    }


def sizes(ctx: ScenarioContext) -> dict[str, Any]:
    if ctx.quick:
        return {"objects": 6, "max_wait": 25.0, "min_matches": 3, "accept_confidence": 0.66}
    return {"objects": 12, "max_wait": 240.0, "min_matches": None, "accept_confidence": None}


def object_kinds(n: int, seed: int) -> list[str]:
    """A seeded mix of ``n`` stiffness classes, each class at least once when n >= 3."""
    rng = random.Random(f"glove:{seed}")
    kinds = list(STIFFNESS)[: min(n, 3)] + [rng.choice(STIFFNESS) for _ in range(n - 3)]
    rng.shuffle(kinds)
    return kinds


def grip_alone(kinds: list[str], seed: int) -> tuple[list[GripOutcome], list[GripOutcome], float]:
    """The bare simulation: every object gripped with its true label and with a guess;
    returns (truth outcomes, guess outcomes, wall seconds)."""
    start = time.perf_counter()
    rng = random.Random(f"glove-guess:{seed}")
    scene = make_gripper_scene(kinds)
    try:
        gripper = StiffnessGripper(scene)
        truth = [gripper.grip(obj, obj.stiffness, source="truth") for obj in scene.objects]
        guess = [gripper.grip(obj, rng.choice(STIFFNESS), source="guess") for obj in scene.objects]
    finally:
        scene.close()
    return truth, guess, time.perf_counter() - start


def run(ctx: ScenarioContext) -> dict[str, Any]:
    size = sizes(ctx)
    kinds = object_kinds(int(size["objects"]), ctx.seed)
    say = ctx.progress
    say("glove: gripping with true labels and with guesses", 0.02)
    truth, guess, alone_wall = grip_alone(kinds, ctx.seed)

    robot = Client(ctx.base_url, ctx.robot_token, timeout=30.0)
    burst, rate = game_pace(ctx.accounts)
    world = LockedWorld()
    for k, (kind, png, box) in enumerate(ground_truth()):
        world.add(tile_like(decode_png(png), box), Fact(f"gt:{k}", kind, "ground_truth"))
    crowd = Crowd(
        ctx.base_url,
        GROUP,
        world,
        players=ctx.players,
        seed=ctx.seed,
        burst=burst,
        actions_per_second=rate,
        logins=player_logins(ctx.accounts),
        progress=say,
    )
    crowd.warm_up(max_seconds=60.0 if ctx.quick else 180.0)

    scene = make_gripper_scene(kinds, render_size=(160, 160))
    gripper = StiffnessGripper(scene, max_wait=float(size["max_wait"]))
    frames: list[str] = []

    def describe() -> dict[str, Any]:
        assert gripper.current is not None
        return {"object": gripper.current.name}

    def before_ask(image_png: bytes, box: Any) -> None:
        obj = gripper.current
        assert obj is not None
        image = decode_png(image_png)
        world.add(tile_like(image, box), Fact(f"request:{obj.name}", obj.stiffness, "request"))
        if len(frames) < 3:
            x, y, w, h = box
            framed = image.copy()
            framed[y, x : x + w] = framed[y + h - 1, x : x + w] = (0, 90, 255)
            framed[y : y + h, x] = framed[y : y + h, x + w - 1] = (0, 90, 255)
            name = f"frame_asked_{len(frames) + 1}.png"
            save_png(ctx.out_dir / name, framed)
            frames.append(name)

    def on_ask(label_id: int, image_png: bytes, box: Any) -> None:
        crowd.announce()
        say(f"glove: asked about {gripper.current.name if gripper.current else '?'}", None)

    options = {k: size[k] for k in ("min_matches", "accept_confidence") if size[k] is not None}
    inbox = JobInbox(
        robot,
        GROUP,
        JOB_KIND,
        describe=describe,
        before_ask=before_ask,
        on_ask=on_ask,
        request_options=options,
    )
    gripper.ask, gripper.poll = inbox.ask, inbox.poll

    def idle(seconds: float) -> None:
        say(
            f"glove: waiting for people ({len(inbox.answers)}/{len(inbox.asked_at)} answered)", None
        )
        time.sleep(seconds)

    gripper.idle = idle
    crowd.start()
    start = time.perf_counter()
    try:
        asked = gripper.handle(scene.objects, guess=lambda obj: "medium")
    finally:
        crowd.stop()
    wall = time.perf_counter() - start
    by_name = {payload["object"]: label_id for label_id, payload in inbox.payloads.items()}
    for outcome in asked:
        label_id = by_name.get(outcome.object)
        if label_id is not None and outcome.source == "crowd":
            inbox.finish(
                label_id,
                {"outcome": outcome.outcome, "label": outcome.label, "force": outcome.force},
                ok=outcome.outcome == "lifted",
            )
    withdrawn = inbox.withdraw_open()
    robot.session.close()
    scene.close()
    say("glove: done", 1.0)

    outcomes = truth + asked + guess
    report = GripReport(outcomes)
    counts = report.counts()
    report_dict = {
        "scenario": NAME,
        "quick": ctx.quick,
        "seed": ctx.seed,
        "objects": kinds,
        "by_source": counts,
        "lift_rate": {
            source: row["lifted"] / max(sum(row.values()), 1) for source, row in counts.items()
        },
        "crowd_labels_right": _share([o.label == o.truth for o in asked if o.source == "crowd"]),
        "jobs": {
            "kind": JOB_KIND,
            "requests": len(inbox.asked_at),
            "jobs_claimed": len(inbox.jobs),
            "claims": inbox.claims,
            "withdrawn_unanswered": withdrawn,
            "request_to_job_s": _stats(inbox.wait_seconds()),
        },
        "players": crowd.stats(),
        "wall_seconds": {"without_people": alone_wall, "with_people": wall},
        "actions": {"without_people": len(truth) + len(guess), "with_people": len(asked)},
        "grips": [o.as_dict() for o in outcomes],
        "frames": frames,
    }
    if _plot(ctx, counts):
        report_dict["plots"] = ["glove.png"]
    return report_dict


def _share(values: list[bool]) -> float | None:
    return float(np.mean(values)) if values else None


def _stats(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    return {"mean": float(np.mean(values)), "max": float(np.max(values)), "n": len(values)}


def _plot(ctx: ScenarioContext, counts: dict[str, dict[str, int]]) -> bool:
    plt = plt_or_none()
    if plt is None:
        return False
    sources = [s for s in ("truth", "crowd", "guess") if s in counts]
    colours = {"lifted": "#2a9d8f", "crushed": "#e63946", "slipped": "#e9c46a"}
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    bottom = np.zeros(len(sources))
    for outcome in OUTCOMES:
        values = np.array([counts[s][outcome] for s in sources], dtype=float)
        ax.bar(sources, values, bottom=bottom, color=colours[outcome], label=outcome)
        bottom += values
    ax.set_ylabel("grips")
    ax.set_xlabel("where the stiffness label came from")
    ax.set_title("Stiffness-aware gripper: outcome by label source")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(ctx.out_dir / "glove.png", dpi=110)
    plt.close(fig)
    return True
