"""PURE of Django: the bottle sorter of seed 001 §4.4 acting on people's answers.

The MuJoCo :class:`~robots.sim.bottles.BottleSorter` sorts one table of bottles twice,
with the same detections:

1. **without people**: unsure bottles (confidence < 0.9) go to the bin of the detector's
   class (a guess);
2. **with people**: every unsure bottle is rendered from the robot's head camera and
   posted as a label request of the platform group ``sim-bottle-kind`` through the SDK,
   with ``on_accept_job={"kind": "sort_bottle", ...}``; simulated players play the real
   game over HTTP meanwhile; when a label is accepted the platform creates the robot's
   ``sort_bottle`` job, the robot claims it from the queue, sorts the bottle into the
   bin of the answer and reports the outcome on the job. Confident bottles are sorted
   while people play; a bottle without an answer after ``max_wait`` is guessed.

The report gives sorting accuracy (all, confident, unsure) and latency (simulation
seconds from the first look to the bottle at rest in a bin; the robot idles in real
time while it waits, so waiting for people counts) for both runs, the jobs and the
players' numbers; ``bottles.png`` plots them and ``frame_*.png`` are renders.
"""

from __future__ import annotations

import functools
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
from robots.sim.bottles import (
    CLASSES,
    CONFIDENT,
    KINDS,
    BottleSorter,
    Detector,
    SortReport,
    make_bottle_scene,
)
from robots.sim.crowd import Fact
from robots.sim.vision import encode_png, object_box, pad_box

NAME = "bottles"
DESCRIPTION = (
    "Bottle sorter (seed 001 §4.4): asks people about bottles below 90 % confidence and "
    "sorts them when the label's robot job arrives; accuracy and latency with and without people."
)
GROUP = "sim-bottle-kind"
JOB_KIND = "sort_bottle"


@functools.lru_cache(maxsize=2)
def ground_truth(
    per_class: int = 4, seed: int = 1000
) -> tuple[tuple[str, bytes, tuple[int, int, int, int]], ...]:
    """Renders of bottles of each kind with their boxes: ``(kind, png, box)``, the same
    every time for the same arguments (the group's ground truth and honeypots)."""
    kinds = [kind for kind in CLASSES for _ in range(per_class)]
    scene = make_bottle_scene(len(kinds), classes=kinds, random_state=seed)
    out = []
    try:
        for bottle in scene.bottles:
            lookat = scene.position(bottle) + [0.0, 0.0, KINDS[bottle.kind].height / 2]
            image = scene.render(lookat=lookat)
            mask = scene.render_mask(bottle.body_id, lookat=lookat)
            height, width = image.shape[:2]
            box = object_box(mask, dilate=1, min_area=4) or (0, 0, width, height)
            out.append((bottle.kind, encode_png(image), pad_box(box, 4, width, height)))
    finally:
        scene.close()
    return tuple(out)


def platform_groups(seed: int = 0) -> dict[str, dict[str, Any]]:
    """The platform group this scenario needs (``run_scenario`` creates it once)."""
    return {
        GROUP: {
            "description": "Bottle kinds of the simulated bottle sorter (run_scenario bottles).",
            "attributes": list(CLASSES),
            "ground_truth": [(kind, png, list(box)) for kind, png, box in ground_truth()],
        }
    }


def _world() -> LockedWorld:
    world = LockedWorld()
    for k, (kind, png, box) in enumerate(ground_truth()):
        world.add(tile_like(decode_png(png), box), Fact(f"gt:{k}", kind, "ground_truth"))
    return world


def sizes(ctx: ScenarioContext) -> dict[str, Any]:
    if ctx.quick:
        return {"bottles": 6, "max_wait": 25.0, "min_matches": 3, "accept_confidence": 0.66}
    return {"bottles": 16, "max_wait": 240.0, "min_matches": None, "accept_confidence": None}


def sort_without_people(n_bottles: int, seed: int) -> tuple[SortReport, float]:
    """The bare simulation: sort with guesses for unsure bottles; (report, wall seconds)."""
    start = time.perf_counter()
    scene = make_bottle_scene(n_bottles, random_state=seed)
    try:
        report = BottleSorter(scene, Detector(random_state=seed)).run()
    finally:
        scene.close()
    return report, time.perf_counter() - start


def run(ctx: ScenarioContext) -> dict[str, Any]:
    size = sizes(ctx)
    n = int(size["bottles"])
    say = ctx.progress
    say("bottles: sorting without people", 0.02)
    guess, guess_wall = sort_without_people(n, ctx.seed)

    robot = Client(ctx.base_url, ctx.robot_token, timeout=30.0)
    burst, rate = game_pace(ctx.accounts)
    world = _world()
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

    scene = make_bottle_scene(n, random_state=ctx.seed)
    save_png(ctx.out_dir / "frame_start.png", scene.render())
    sorter = BottleSorter(scene, Detector(random_state=ctx.seed))
    asked_frames: list[str] = []

    def describe() -> dict[str, Any]:
        assert sorter.current is not None
        return {"bottle": sorter.current.name}

    def before_ask(image_png: bytes, box: Any) -> None:
        truth, record = sorter.current_truth, sorter.current
        assert truth is not None and record is not None
        world.add(
            tile_like(decode_png(image_png), box), Fact(f"request:{record.name}", truth, "request")
        )

    def on_ask(label_id: int, image_png: bytes, box: Any) -> None:
        crowd.announce()
        image = decode_png(image_png)
        if len(asked_frames) < 3:
            name = f"frame_asked_{len(asked_frames) + 1}.png"
            x, y, w, h = box
            framed = image.copy()
            framed[y, x : x + w] = framed[y + h - 1, x : x + w] = (255, 220, 0)
            framed[y : y + h, x] = framed[y : y + h, x + w - 1] = (255, 220, 0)
            save_png(ctx.out_dir / name, framed)
            asked_frames.append(name)
        say(f"bottles: asked about {sorter.current.name if sorter.current else '?'}", None)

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
    sorter.ask, sorter.poll = inbox.ask, inbox.poll
    sorter.max_wait = float(size["max_wait"])

    def idle(seconds: float) -> None:
        done = len(inbox.answers)
        say(f"bottles: waiting for people ({done}/{len(inbox.asked_at)} answered)", None)
        time.sleep(seconds)

    sorter.idle = idle
    crowd.start()
    start = time.perf_counter()
    try:
        asked_report = sorter.run()
    finally:
        crowd.stop()
    wall = time.perf_counter() - start
    save_png(ctx.out_dir / "frame_end.png", scene.render())
    scene.close()
    by_name = {payload["bottle"]: label_id for label_id, payload in inbox.payloads.items()}
    for record in asked_report.records:
        label_id = by_name.get(record.name)
        if label_id is not None and record.source == "crowd":
            inbox.finish(
                label_id,
                {
                    "landed_in": record.landed_in,
                    "label": record.label,
                    "sorted_at": record.sorted_at,
                },
                ok=record.landed_in is not None,
            )
    withdrawn = inbox.withdraw_open()
    robot.session.close()
    say("bottles: done", 1.0)

    asked = [r for r in asked_report.records if r.asked_at is not None]
    crowd_rows = [r for r in asked_report.records if r.source == "crowd"]
    report = {
        "scenario": NAME,
        "quick": ctx.quick,
        "seed": ctx.seed,
        "threshold": CONFIDENT,
        "without_people": guess.summary(),
        "with_people": asked_report.summary(),
        "asked_only_below_threshold": all(r.confidence < CONFIDENT for r in asked)
        and all(r.asked_at is not None for r in asked_report.records if r.confidence < CONFIDENT),
        "crowd_sorted_correct": _share([r.correct for r in crowd_rows]),
        "jobs": {
            "kind": JOB_KIND,
            "requests": len(inbox.asked_at),
            "jobs_claimed": len(inbox.jobs),
            "claims": inbox.claims,
            "withdrawn_unanswered": withdrawn,
            "request_to_job_s": _stats(inbox.wait_seconds()),
        },
        "players": crowd.stats(),
        "wall_seconds": {"without_people": guess_wall, "with_people": wall},
        "actions": {"without_people": guess.actions, "with_people": asked_report.actions},
        "bottles": [
            {
                "name": r.name,
                "truth": r.truth,
                "detected": r.detected,
                "confidence": round(r.confidence, 4),
                "source": r.source,
                "label": r.label,
                "landed_in": r.landed_in,
                "correct": r.correct,
                "sorted_at": r.sorted_at,
                "label_wait_s": (
                    None
                    if r.answered_at is None or r.asked_at is None
                    else r.answered_at - r.asked_at
                ),
            }
            for r in asked_report.records
        ],
        "frames": ["frame_start.png", *asked_frames, "frame_end.png"],
    }
    if _plot(ctx, guess, asked_report):
        report["plots"] = ["bottles.png"]
    return report


def _share(values: list[bool]) -> float | None:
    return float(np.mean(values)) if values else None


def _stats(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    return {"mean": float(np.mean(values)), "max": float(np.max(values)), "n": len(values)}


def _plot(ctx: ScenarioContext, guess: SortReport, asked: SortReport) -> bool:
    plt = plt_or_none()
    if plt is None:
        return False
    fig, (bars, times) = plt.subplots(1, 2, figsize=(11, 4.2))
    runs = [("without people", guess), ("with people", asked)]
    x = np.arange(3)
    for k, (label, rep) in enumerate(runs):
        s = rep.summary()
        values = [s["accuracy"], s["accuracy_confident"] or 0.0, s["accuracy_unsure"] or 0.0]
        bars.bar(x + (k - 0.5) * 0.38, values, 0.38, label=label)
    bars.set_xticks(x, ["all bottles", "confident (≥ 0.9)", "unsure (< 0.9)"])
    bars.set_ylim(0, 1.05)
    bars.set_ylabel("sorted into the right bin")
    bars.set_title("Sorting accuracy")
    bars.legend(loc="lower left", fontsize=8)
    colours = {"detector": "#2a9d8f", "crowd": "#e9c46a", "guess": "#e63946"}
    for k, (_label, rep) in enumerate(runs):
        jitter = np.random.default_rng(k).uniform(-0.15, 0.15, len(rep.records))
        for i, r in enumerate(rep.records):
            if r.sorted_at is None:
                continue
            times.scatter(
                r.sorted_at,
                k + jitter[i],
                color=colours.get(r.source, "#888"),
                marker="o" if r.correct else "x",
                s=40,
            )
    times.set_yticks([0, 1], [label for label, _ in runs])
    times.set_xlabel("bottle at rest in a bin (simulation s from the first look)")
    times.set_title("Latency by label source (x = wrong bin)", fontsize=10)
    for source, colour in colours.items():
        times.scatter([], [], color=colour, label=source)
    times.set_ylim(-0.5, 1.9)
    times.legend(fontsize=8, loc="upper left", ncol=3)
    fig.suptitle(
        f"Bottle sorter: {len(asked.records)} bottles, {asked.n_asked} asked of the platform",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(ctx.out_dir / "bottles.png", dpi=110)
    plt.close(fig)
    return True
