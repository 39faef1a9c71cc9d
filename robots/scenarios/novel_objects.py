"""PURE of Django: seed 002's novel-object pipeline end to end, people in the loop.

The robot captures a table of unknown objects (4 base positions x several views, some
frames smeared by camera motion), keeps the sharp frames (blur filter), and asks people:

1. **outline** HITs on the sharp frames (3 workers per frame) → consensus masks (objects
   outlined by at least 2 workers);
2. **group** HITs over masked crops of those masks on a neutral background (up to 20 per
   HIT, every crop in 2 HITs so the answers link up, 3 workers each) → the clustering of
   all answers; clusters of ≥ 5 crops are objects;
3. per object, 16 candidate models (visual hulls, :mod:`robots.sim.hull`) rendered as
   turntables → **grade** HITs (sets of 4 within the object, every model shown 3 times,
   one worker per set) → the best model, or "unusable" when its mean grade is under 6;
4. the robot grasps each object with its best model, lifts it and drops it in a bin
   (:mod:`robots.sim.novel_grasp`), ``runs`` times per object at random poses.

It reports the paper's two metrics -- task completion (object in the bin) and flawless
execution -- next to seed 002's 85.7 % and 61.9 %, with the blur filter's decisions, the
crowd's answer shares (Table I's categories), how good the chosen models are against the
best candidate, and PNGs.

Two ways to ask the people, one interface (:class:`PlatformCrowd`, :class:`LocalCrowd`):

* :class:`PlatformCrowd` -- the real platform over HTTP: the robot uploads images and
  posts campaigns with :class:`robots.client.Client`; simulated workers
  (:class:`robots.sim.crowd_geometry.GeometryWorker`) accept and submit HITs through the
  worker pages; the requester approves in the admin (:class:`AdminReviewer`) or the
  platform's auto-approval does; the robot reads ``/results/`` and merges all answers of a
  campaign with :mod:`crowdplatform.quality` (grouping and grading link answers across
  HITs, a per-HIT aggregate does not);
* :class:`LocalCrowd` -- the same simulated answers merged by the same
  :mod:`crowdplatform.quality` estimators in process, no platform: what the test suite and
  :func:`grasp_experiment` (``reproduce seed002-grasp``) use.
"""

from __future__ import annotations

import io
import json
import math
import random
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np

from crowdplatform.quality import coco
from crowdplatform.quality.geometry import OutlineConsensus, iou
from crowdplatform.quality.grading import best_per_group, design_grade_sets, grade_summary
from crowdplatform.quality.partition import PartitionConsensus
from robots.scenarios.base import ScenarioContext
from robots.sim.crowd_geometry import (
    MIXES,
    AdminReviewer,
    GeometryWorker,
    PictureWorld,
    draw_skill,
    grade_answer,
    group_answer,
    outline_answer,
    shares,
)
from robots.sim.hull import BoolArray
from robots.sim.novel import (
    LIBRARY,
    CaptureConfig,
    Frame,
    NovelScene,
    Turntable,
    animated_png,
    blur_filter,
    candidate_models,
    capture,
    frame_strip,
    masked_crop,
    pixels_key,
    place_objects,
)
from robots.sim.novel_grasp import grasp_run
from robots.sim.vision import encode_png

NAME = "novel-objects"
DESCRIPTION = (
    "seed 002: capture, blur filter, outline → group → grade HITs, 16 candidate models per "
    "object, grasp with the best one (completion and flawless rates vs 85.7 % / 61.9 %)"
)

PAPER = {"completed": 0.857, "flawless": 0.619, "runs": 21, "models": 13, "unusable": 2}
"""Seed 002 §IV-A: 21 grasp runs (61.9 % = 13/21 flawless, 85.7 % = 18/21 completed);
13 models of which 2 were rated unusable."""

Progress = Callable[[str, "float | None"], None]


def _quiet(message: str, fraction: float | None = None) -> None:
    return None


@dataclass
class NovelConfig:
    """Sizes of one run (``quick``: 3 objects, 160 x 120 frames, 2 views per base)."""

    objects: int = 5
    runs: int = 3  # grasp runs per object
    capture: CaptureConfig = field(default_factory=CaptureConfig)
    quick: bool = False
    turntable_frames: int = 6
    turntable_size: int = 96
    mix: str = "paper"
    outline_workers: int = 3
    group_workers: int = 3
    group_size: int = 20
    min_cluster: int = 5
    baseline: bool = True  # also grasp with a random candidate (no grading)
    seed: int = 0

    @classmethod
    def small(cls, seed: int = 0) -> NovelConfig:
        return cls(
            objects=3,
            runs=2,
            capture=CaptureConfig.quick(),
            quick=True,
            turntable_frames=4,
            turntable_size=64,
            seed=seed,
        )


# --------------------------------------------------------------------------- crowds


@dataclass
class CropItem:
    id: str
    frame: int
    mask: BoolArray
    image: np.ndarray


@dataclass
class GradeItem:
    id: str
    group: str
    frames: list[np.ndarray]


class Crowd(Protocol):
    """How the pipeline asks people (see the module notes)."""

    def outline(self, frames: Sequence[Frame]) -> dict[int, list[BoolArray]]: ...
    def group(self, crops: Sequence[CropItem]) -> list[list[str]]: ...
    def grade(self, items: Sequence[GradeItem]) -> dict[str, Any]: ...
    def report(self) -> dict[str, Any]: ...


def group_hits(ids: Sequence[str], size: int, rng: random.Random) -> list[list[str]]:
    """HITs of at most ``size`` crops in which every crop appears twice (two shuffled
    rounds cut into HITs, the second round shifted by half a HIT) so that the answers
    connect the crops of different HITs."""
    ids = list(ids)
    if len(ids) <= size:
        return [ids] if len(ids) >= 2 else []
    first = ids[:]
    rng.shuffle(first)
    n_hits = math.ceil(len(ids) / size)
    per = math.ceil(len(ids) / n_hits)
    hits = [first[i : i + per] for i in range(0, len(first), per)]
    shift = per // 2
    second = first[shift:] + first[:shift]
    hits += [second[i : i + per] for i in range(0, len(second), per)]
    return [h for h in hits if len(h) >= 2]


def grade_sets(items: Sequence[GradeItem], rng: random.Random) -> list[list[GradeItem]]:
    """Sets of 4 within each group, every item shown 3 times (seed 002 §III-F)."""
    by_group: dict[str, list[GradeItem]] = {}
    for item in items:
        by_group.setdefault(item.group, []).append(item)
    sets: list[list[GradeItem]] = []
    for group_items in by_group.values():
        index = {it.id: it for it in group_items}
        for chosen in design_grade_sets(
            list(index), set_size=4, repeats=3, random_state=rng.randrange(2**31)
        ):
            sets.append([index[i] for i in chosen])
    rng.shuffle(sets)
    return sets


def grades_merge(answers: Sequence[dict[str, Any]], groups: dict[str, str]) -> dict[str, Any]:
    """Mean grades and the winner per group (unusable under 6) of all grade answers."""
    used = [{k: float(v) for k, v in a["grades"].items()} for a in answers if a.get("grades")]
    if not used:
        return {"items": {}, "winners": {}}
    summary = grade_summary(used)
    winners = best_per_group(summary, {i: groups[i] for i in summary}, threshold=6.0)
    return {
        "items": {i: {"mean": g.mean, "n": g.n} for i, g in summary.items()},
        "winners": {
            g: {"item": w.item, "score": w.score, "unusable": w.unusable}
            for g, w in winners.items()
        },
    }


def outlines_merge(
    answers: Sequence[dict[str, Any]], shape: tuple[int, int], *, min_support: int = 2
) -> list[BoolArray]:
    """Consensus masks of one frame's outline answers (objects outlined by at least
    ``min_support`` workers)."""
    outlines = [[p["points"] for p in a.get("polygons") or []] for a in answers]
    if not any(outlines):
        return []
    model = OutlineConsensus(min_iou=0.5, min_support=min_support).fit(outlines, shape)
    return [np.asarray(o.mask, dtype=bool) for o in model.objects_]


class LocalCrowd:
    """The simulated people's answers merged in process (no platform)."""

    def __init__(self, world: PictureWorld, *, mix: str = "paper", seed: int = 0) -> None:
        self.world = world
        self.mix = MIXES[mix]
        self.rng = random.Random(f"local-crowd:{seed}")
        self.tallies: dict[str, Counter[str]] = {
            k: Counter() for k in ("outline", "group", "grade")
        }
        self.workers = {"outline": 3, "group": 3}

    def _skill(self, kind: str) -> str:
        skill = draw_skill(self.mix[kind], self.rng)
        self.tallies[kind][skill] += 1
        return skill

    def outline(self, frames: Sequence[Frame]) -> dict[int, list[BoolArray]]:
        out = {}
        for frame in frames:
            h, w = frame.image.shape[:2]
            masks = self.world.scenes.get(pixels_key(frame.image), {})
            answers = [
                outline_answer(masks, self._skill("outline"), self.rng, width=w, height=h)
                for _ in range(self.workers["outline"])
            ]
            out[frame.index] = outlines_merge(answers, (h, w))
        return out

    def group(self, crops: Sequence[CropItem]) -> list[list[str]]:
        truth = {c.id: self.world.crops.get(pixels_key(c.image)) for c in crops}
        answers = []
        for hit in group_hits([c.id for c in crops], 20, self.rng):
            for _ in range(self.workers["group"]):
                answers.append(
                    group_answer([(i, truth[i]) for i in hit], self._skill("group"), self.rng)
                )
        model = PartitionConsensus(min_size=5, random_state=0).fit([a["bins"] for a in answers])
        return [[str(i) for i in c] for c in model.clusters_]

    def grade(self, items: Sequence[GradeItem]) -> dict[str, Any]:
        answers = []
        for chosen in grade_sets(items, self.rng):
            seen = [(it.id, self.world.models.get(pixels_key(it.frames[0]), 0.0)) for it in chosen]
            answers.append(grade_answer(seen, self._skill("grade"), self.rng))
        return grades_merge(answers, {it.id: it.group for it in items})

    def report(self) -> dict[str, Any]:
        return {
            "crowd": "local (simulated answers merged in process)",
            "answers": {k: dict(v) for k, v in self.tallies.items()},
            "shares": {k: shares([v]) for k, v in self.tallies.items()},
        }


class PlatformCrowd:
    """The pipeline's questions as campaigns on the platform (see the module notes).

    ``reviewer`` approves submitted work in the admin; without one the campaigns ask for
    auto-approval after ``auto_approval_seconds`` and the robot waits for the platform's
    periodic auto-approval (``hits.auto_approve``) to pass.
    """

    def __init__(
        self,
        *,
        base_url: str,
        robot_token: str,
        world: PictureWorld,
        workers: int = 6,
        mix: str = "paper",
        seed: int = 0,
        reviewer: AdminReviewer | None = None,
        worker_accounts: Sequence[dict[str, str]] = (),
        tag: str | None = None,
        auto_approval_seconds: int = 0,
        max_wait: float = 120.0,
        progress: Progress | None = None,
    ) -> None:
        import secrets

        from robots.client import Client

        self.robot = Client(base_url, robot_token, timeout=60.0)
        self.world = world
        self.tag = tag or f"novel{secrets.token_hex(3)}"
        self.rng = random.Random(f"platform-crowd:{seed}")
        self.reviewer = reviewer
        self.auto_approval_seconds = auto_approval_seconds
        self.max_wait = max_wait
        self.say: Progress = progress or _quiet
        mixes = MIXES[mix]
        self.workers: list[GeometryWorker] = []
        for i, account in enumerate(worker_accounts):
            self.workers.append(
                GeometryWorker(
                    account["username"],
                    base_url=base_url,
                    world=world,
                    mix=mixes,
                    seed=seed + i,
                    password=account["password"],
                    sign_up=False,
                )
            )
        for i in range(max(0, workers - len(self.workers))):
            self.workers.append(
                GeometryWorker(
                    f"{self.tag}-w{i}",
                    base_url=base_url,
                    world=world,
                    mix=mixes,
                    seed=seed + 100 + i,
                )
            )
        self.workers = [w for w in self.workers if w.ready]
        if not self.workers:
            raise RuntimeError("no simulated worker could sign up or log in")
        self.campaigns: dict[str, int] = {}
        self.images: dict[str, int] = {}

    def _upload(self, image: np.ndarray | bytes) -> int:
        data = image if isinstance(image, bytes) else encode_png(image)
        return int(self.robot.upload_image(io.BytesIO(data))["id"])

    def _campaign(
        self, kind: str, payloads: list[dict[str, Any]], per_hit: int, config: dict[str, Any]
    ) -> int:
        per_hit = max(1, min(per_hit, len(self.workers)))
        campaign = self.robot.create_campaign(
            kind=kind,
            title=f"{kind} for the novel-object robot ({self.tag})",
            reward="0.02",
            assignments_per_hit=per_hit,
            assignment_duration_seconds=900,
            lifetime_seconds=86400,
            auto_approval_delay_seconds=self.auto_approval_seconds,
            config=config,
            payloads=payloads,
            publish=True,
        )
        self.campaigns[kind] = int(campaign["id"])
        return int(campaign["id"])

    def _answers(self, campaign_id: int, kind: str, expected: int) -> list[dict[str, Any]]:
        """Let the workers do every HIT, approve, and return the result rows."""
        busy = True
        before = sum(w.submitted for w in self.workers)
        done = 0
        while busy:
            busy = False
            for worker in self.workers:
                busy |= worker.work(campaign_id, kind)
            done = sum(w.submitted for w in self.workers) - before
            self.say(f"{kind}: {done}/{expected} answers submitted", None)
        deadline = time.monotonic() + self.max_wait
        while True:
            if self.reviewer is not None:
                self.reviewer.approve_campaign(campaign_id)
            rows = list(self.robot.paginate(f"/api/v1/campaigns/{campaign_id}/results/"))
            approved = sum(len(r["answers"]) for r in rows)
            if approved >= done or time.monotonic() > deadline:
                break
            self.say(f"{kind}: waiting for approval ({approved}/{done})", None)
            time.sleep(1.0)
        if approved < done:
            raise TimeoutError(
                f"{kind} campaign {campaign_id}: {approved} of {done} answers approved after "
                f"{self.max_wait:.0f} s (no reviewer and no auto-approval running?)"
            )
        return rows

    def outline(self, frames: Sequence[Frame]) -> dict[int, list[BoolArray]]:
        by_image: dict[int, Frame] = {}
        payloads = []
        for frame in frames:
            image_id = self._upload(frame.image)
            by_image[image_id] = frame
            payloads.append({"image_id": image_id})
        cid = self._campaign("outline", payloads, 3, {"max_rounds": 1})
        rows = self._answers(cid, "outline", 3 * len(payloads))
        out: dict[int, list[BoolArray]] = {f.index: [] for f in frames}
        for row in rows:
            frame = by_image[int(row["payload"]["image_id"])]
            aggregate = row.get("aggregate") or {}
            out[frame.index] = [
                coco.decode(obj["mask"]).astype(bool)
                for obj in aggregate.get("objects", [])
                if int(obj.get("support", 0)) >= 2
            ]
        return out

    def group(self, crops: Sequence[CropItem]) -> list[list[str]]:
        images = {c.id: self._upload(c.image) for c in crops}
        payloads = [
            {"crops": [{"id": i, "image_id": images[i]} for i in hit]}
            for hit in group_hits(list(images), 20, self.rng)
        ]
        if not payloads:
            return []
        cid = self._campaign("group", payloads, 3, {"min_size": 5})
        rows = self._answers(cid, "group", 3 * len(payloads))
        partitions = [a["answer"]["bins"] for r in rows for a in r["answers"]]
        if not partitions:
            return []
        model = PartitionConsensus(min_size=5, random_state=0).fit(partitions)
        return [[str(i) for i in c] for c in model.clusters_]

    def grade(self, items: Sequence[GradeItem]) -> dict[str, Any]:
        images = {it.id: self._upload(animated_png(it.frames)) for it in items}
        payloads = [
            {
                "items": [
                    {"id": it.id, "kind": "animation", "image_id": images[it.id], "group": it.group}
                    for it in chosen
                ]
            }
            for chosen in grade_sets(items, self.rng)
        ]
        cid = self._campaign("grade", payloads, 1, {"unusable_below": 6})
        rows = self._answers(cid, "grade", len(payloads))
        answers = [a["answer"] for r in rows for a in r["answers"]]
        return grades_merge(answers, {it.id: it.group for it in items})

    def report(self) -> dict[str, Any]:
        tallies: dict[str, list[dict[str, int]]] = {}
        for worker in self.workers:
            for kind, tally in worker.answers.items():
                tallies.setdefault(kind, []).append(tally)
        return {
            "crowd": "platform (HTTP: campaigns, worker pages, admin review)",
            "campaigns": self.campaigns,
            "workers": len(self.workers),
            "answers": {k: {s: sum(t[s] for t in v) for s in v[0]} for k, v in tallies.items()},
            "shares": {k: shares(v) for k, v in tallies.items()},
            "unknown_pictures": sum(w.unknown_pictures for w in self.workers),
            "refused_answers": sum(w.refused for w in self.workers),
        }


# --------------------------------------------------------------------------- the pipeline


def _truth_of(mask: BoolArray, truth: dict[int, BoolArray]) -> int | None:
    best, best_iou = None, 0.3
    for obj, true_mask in truth.items():
        score = iou(mask, true_mask)
        if score > best_iou:
            best, best_iou = obj, score
    return best


def _colour(crops: Sequence[CropItem]) -> tuple[float, float, float, float]:
    pixels = np.concatenate(
        [
            c.image.reshape(-1, 3)[np.any(c.image.reshape(-1, 3) != (236, 238, 242), axis=1)]
            for c in crops
        ]
    )
    if not len(pixels):
        return (0.7, 0.7, 0.7, 1.0)
    mean = np.median(pixels, axis=0) / 255.0
    return (float(mean[0]), float(mean[1]), float(mean[2]), 1.0)


def run_pipeline(
    crowd_factory: Callable[[PictureWorld], Crowd],
    config: NovelConfig,
    *,
    out_dir: Path | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Run the whole pipeline with the people of ``crowd_factory(world)``; returns the
    JSON-ready report (and writes its PNGs into ``out_dir`` when given)."""
    say: Progress = progress or _quiet
    t0 = time.monotonic()
    rng = np.random.default_rng(config.seed)
    placements = place_objects(LIBRARY[: config.objects], rng)
    world = PictureWorld()
    timings: dict[str, float] = {}

    # 1. image acquisition and the blur filter
    say("capturing", 0.0)
    cap = config.capture
    with NovelScene(placements, cap.width, cap.height) as scene:
        frames = capture(scene, cap, rng)
        renders = scene.renders
    kept = blur_filter(frames, burst=cap.burst)
    blur = {
        "frames": len(frames),
        "blurred": sum(f.blur > 0 for f in frames),
        "kept": len(kept),
        "blurred_kept": sum(f.blur > 0 and f.kept for f in frames),
        "sharp_dropped": sum(f.blur == 0 and not f.kept for f in frames),
    }
    for frame in kept:
        world.scenes[pixels_key(frame.image)] = frame.truth
    timings["capture"] = time.monotonic() - t0
    crowd = crowd_factory(world)

    # 2. outlines -> consensus masks
    say(f"outline HITs on {len(kept)} sharp frames", 0.15)
    t = time.monotonic()
    masks = crowd.outline(kept)
    timings["outline"] = time.monotonic() - t
    by_index = {f.index: f for f in kept}
    crops: list[CropItem] = []
    crop_truth: dict[str, int | None] = {}
    for index, frame_masks in masks.items():
        frame = by_index[index]
        for k, mask in enumerate(frame_masks):
            crop = CropItem(f"f{index}-m{k}", index, mask, masked_crop(frame.image, mask))
            crops.append(crop)
            crop_truth[crop.id] = _truth_of(mask, frame.truth)
            world.crops[pixels_key(crop.image)] = crop_truth[crop.id]
    mask_quality = [
        iou(c.mask, by_index[c.frame].truth[crop_truth[c.id]])  # type: ignore[index]
        for c in crops
        if crop_truth[c.id] is not None
    ]

    # 3. grouping -> clusters of >= 5
    say(f"group HITs over {len(crops)} masked crops", 0.3)
    t = time.monotonic()
    clusters = crowd.group(crops)
    timings["group"] = time.monotonic() - t
    crop_by_id = {c.id: c for c in crops}

    # 4. candidate models, turntables -> grading
    say(f"{len(clusters)} clusters: 16 candidate models each", 0.45)
    t = time.monotonic()
    objects: list[dict[str, Any]] = []
    items: list[GradeItem] = []
    candidates_of: dict[str, Any] = {}
    turntable_renders = 0
    look_alike = 0
    for j, cluster in enumerate(clusters):
        members = [crop_by_id[i] for i in cluster if i in crop_by_id]
        votes = Counter(crop_truth[c.id] for c in members)
        true_obj, _ = votes.most_common(1)[0]
        by_frame: dict[int, BoolArray] = {}
        for c in members:
            by_frame[c.frame] = by_frame.get(c.frame, np.zeros_like(c.mask)) | c.mask
        frame_ids = sorted(by_frame)
        cands = candidate_models(
            [by_frame[i] for i in frame_ids],
            [by_index[i].camera for i in frame_ids],
            quick=config.quick,
            truth=placements[true_obj] if true_obj is not None else None,
        )
        name = f"object-{j + 1}"
        candidates_of[name] = (cands, true_obj)
        table = Turntable([c.mesh for c in cands], _colour(members), size=config.turntable_size)
        for k, cand in enumerate(cands):
            shots = table.frames(k, config.turntable_frames)
            key = pixels_key(shots[0])
            if key in world.models and world.models[key] != cand.quality:
                look_alike += 1  # two different models whose turntables start alike
            world.models[key] = cand.quality
            items.append(GradeItem(f"{name}:{cand.key}", name, shots))
        turntable_renders += table.renders
        table.close()
        objects.append(
            {
                "name": name,
                "crops": len(members),
                "views": len(frame_ids),
                "true_object": placements[true_obj].obj.name if true_obj is not None else None,
                "purity": votes.most_common(1)[0][1] / len(members),
                "candidates": {c.key: round(c.quality, 4) for c in cands},
            }
        )
    timings["models"] = time.monotonic() - t
    say(f"grade HITs over {len(items)} candidate turntables", 0.6)
    t = time.monotonic()
    grading = crowd.grade(items) if items else {"items": {}, "winners": {}}
    timings["grade"] = time.monotonic() - t

    # 5. grasp with the best model
    say("grasping", 0.75)
    t = time.monotonic()
    runs: list[dict[str, Any]] = []
    grasp_rng = np.random.default_rng(config.seed + 7)
    grasp_frames: list[np.ndarray] = []
    baseline: list[dict[str, Any]] = []
    baseline_rng = np.random.default_rng(config.seed + 11)
    for entry in objects:
        cands, true_obj = candidates_of[entry["name"]]
        winner = grading["winners"].get(entry["name"])
        entry["best_possible"] = round(max((c.quality for c in cands), default=0.0), 4)
        if winner is None or true_obj is None or not cands:
            entry["model"] = None
            continue
        key = winner["item"].split(":", 1)[1]
        chosen = next(c for c in cands if c.key == key)
        entry.update(
            model=key,
            grade=round(float(winner["score"]), 3),
            unusable=bool(winner["unusable"]),
            model_quality=round(chosen.quality, 4),
        )
        if winner["unusable"]:
            continue
        for r in range(config.runs):
            frames_out = grasp_frames if not grasp_frames and r == 0 else None
            outcome = grasp_run(
                placements[true_obj].obj,
                chosen.points,
                placements[true_obj],
                grasp_rng,
                frames=frames_out,
                render=(320, 240) if frames_out is not None else None,
            )
            runs.append({"object": entry["name"], **outcome.as_dict()})
        if config.baseline:
            # the same object grasped with a candidate drawn at random: no grading at all
            for _ in range(config.runs):
                pick = cands[int(baseline_rng.integers(len(cands)))]
                outcome = grasp_run(
                    placements[true_obj].obj, pick.points, placements[true_obj], grasp_rng
                )
                baseline.append(
                    {
                        "object": entry["name"],
                        "model": pick.key,
                        "quality": pick.quality,
                        **outcome.as_dict(),
                    }
                )
    timings["grasp"] = time.monotonic() - t

    attempted = len(runs)
    completed = sum(r["completed"] for r in runs)
    flawless = sum(r["flawless"] for r in runs)
    ours: dict[str, Any] = {
        "completed": completed / attempted if attempted else None,
        "flawless": flawless / attempted if attempted else None,
        "runs": attempted,
        "models": sum(1 for o in objects if o.get("model")),
        "unusable": sum(1 for o in objects if o.get("unusable")),
    }
    reasons = Counter(reason for r in runs for reason in r["reasons"])
    report: dict[str, Any] = {
        "scenario": NAME,
        "seed": config.seed,
        "quick": config.quick,
        "paper": PAPER,
        "ours": ours,
        "difference": {
            k: (round(float(ours[k]) - PAPER[k], 4) if ours[k] is not None else None)
            for k in ("completed", "flawless")
        },
        "objects_on_table": [p.obj.name for p in placements],
        "blur_filter": blur,
        "outline": {
            "masks": sum(len(m) for m in masks.values()),
            "mean_mask_iou": float(np.mean(mask_quality)) if mask_quality else None,
        },
        "group": {
            "crops": len(crops),
            "clusters": len(clusters),
            "sizes": [len(c) for c in clusters],
        },
        "models": objects,
        "grading": {
            "chosen_quality_mean": _mean([o.get("model_quality") for o in objects]),
            "best_quality_mean": _mean([o.get("best_possible") for o in objects]),
        },
        "grasp_runs": runs,
        "per_object": {
            o["name"]: {
                "object": o["true_object"],
                "runs": sum(r["object"] == o["name"] for r in runs),
                "completed": sum(r["completed"] for r in runs if r["object"] == o["name"]),
                "flawless": sum(r["flawless"] for r in runs if r["object"] == o["name"]),
                "unusable": bool(o.get("unusable")),
            }
            for o in objects
        },
        "random_model_baseline": {
            "runs": len(baseline),
            "completed": _share([b["completed"] for b in baseline]),
            "flawless": _share([b["flawless"] for b in baseline]),
            "mean_quality": _mean([b["quality"] for b in baseline]),
            "what": "the same objects grasped with one of the 16 candidates drawn at random "
            "(no grading): what the crowd's choice is worth",
        },
        "failure_reasons": dict(reasons),
        "crowd": crowd.report(),
        "renders": {"capture": renders, "turntable": turntable_renders},
        "look_alike_turntables": look_alike,
        "seconds": dict(timings, total=time.monotonic() - t0),
        "notes": [
            "simulated people (seed 002 Table I shares) and a simulated robot; recognition is the "
            "true pose plus 3 mm / 2 degrees of noise; models are visual hulls, not PMVS + Poisson",
        ],
    }
    if out_dir is not None:
        report["files"] = write_pngs(
            out_dir, frames, kept, masks, crops, items, objects, grasp_frames, report
        )
    say("done", 1.0)
    return report


def _share(flags: Sequence[bool]) -> float | None:
    return round(sum(flags) / len(flags), 4) if flags else None


def _mean(values: Sequence[float | None]) -> float | None:
    got = [float(v) for v in values if v is not None]
    return round(float(np.mean(got)), 4) if got else None


# --------------------------------------------------------------------------- pictures


def _label(image: np.ndarray, text: str, colour: tuple[int, int, int]) -> np.ndarray:
    out = np.ascontiguousarray(image.copy())
    cv2.rectangle(out, (0, 0), (out.shape[1] - 1, out.shape[0] - 1), colour, 3)
    (width, height), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.35, 1)
    cv2.rectangle(out, (3, 3), (7 + width, 8 + height), (30, 30, 30), -1)
    cv2.putText(
        out, text, (5, 5 + height), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (255, 255, 255), 1, cv2.LINE_AA
    )
    return out


def _grid(tiles: Sequence[np.ndarray], columns: int) -> np.ndarray:
    h = max(t.shape[0] for t in tiles)
    w = max(t.shape[1] for t in tiles)
    rows = math.ceil(len(tiles) / columns)
    sheet = np.full((rows * h, columns * w, 3), 255, np.uint8)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, columns)
        sheet[r * h : r * h + tile.shape[0], c * w : c * w + tile.shape[1]] = tile[..., :3]
    return sheet


def write_pngs(
    out_dir: Path,
    frames: Sequence[Frame],
    kept: Sequence[Frame],
    masks: dict[int, list[BoolArray]],
    crops: Sequence[CropItem],
    items: Sequence[GradeItem],
    objects: Sequence[dict[str, Any]],
    grasp_frames: Sequence[np.ndarray],
    report: dict[str, Any],
) -> list[str]:
    """capture.png (every frame, kept green / dropped red, blur and energy), masks.png
    (consensus masks over the kept frames), candidates.png (the best and worst candidate
    turntables of each object with their grade), grasp.png (a grasp run) and rates.png."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    tiles = [
        _label(
            f.image,
            f"b{f.base}v{f.view} {f'blur {f.blur:.0f}px' if f.blur else 'sharp'} e{f.energy:.0f}",
            (40, 170, 60) if f.kept else (220, 40, 40),
        )
        for f in frames
    ]
    columns = max(3, len(frames) // 4)
    cv2.imwrite(
        str(out_dir / "capture.png"), cv2.cvtColor(_grid(tiles, columns), cv2.COLOR_RGB2BGR)
    )
    written.append("capture.png")
    palette = [
        (230, 25, 75),
        (60, 180, 75),
        (67, 99, 216),
        (245, 130, 49),
        (145, 30, 180),
        (66, 212, 244),
    ]
    overlays = []
    for f in kept:
        out = f.image.astype(np.float64)
        for k, mask in enumerate(masks.get(f.index, [])):
            out[mask] = 0.45 * out[mask] + 0.55 * np.array(palette[k % len(palette)])
        overlays.append(out.astype(np.uint8))
    if overlays:
        cv2.imwrite(
            str(out_dir / "masks.png"),
            cv2.cvtColor(_grid(overlays, min(4, len(overlays))), cv2.COLOR_RGB2BGR),
        )
        written.append("masks.png")
    strips = []
    by_id = {it.id: it for it in items}
    for entry in objects:
        ranked = sorted(entry["candidates"].items(), key=lambda kv: kv[1])
        if not ranked:
            continue
        for key, quality in (ranked[-1], ranked[0]):
            item = by_id.get(f"{entry['name']}:{key}")
            if item is not None:
                strip = frame_strip(item.frames)
                strips.append(
                    _label(strip, f"{entry['name']} {key} IoU {quality:.2f}", (90, 90, 90))
                )
    if strips:
        cv2.imwrite(
            str(out_dir / "candidates.png"), cv2.cvtColor(_grid(strips, 1), cv2.COLOR_RGB2BGR)
        )
        written.append("candidates.png")
    if grasp_frames:
        cv2.imwrite(
            str(out_dir / "grasp.png"), cv2.cvtColor(frame_strip(grasp_frames), cv2.COLOR_RGB2BGR)
        )
        written.append("grasp.png")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return written
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    names = ["task completion", "flawless execution"]
    paper = [report["paper"]["completed"], report["paper"]["flawless"]]
    ours = [report["ours"]["completed"] or 0.0, report["ours"]["flawless"] or 0.0]
    x = np.arange(2)
    base = report["random_model_baseline"]
    randomly = [base["completed"] or 0.0, base["flawless"] or 0.0]
    runs = (report["paper"]["runs"], report["ours"]["runs"], base["runs"])
    ax.bar(x - 0.27, paper, 0.26, label=f"seed 002 ({runs[0]} runs)", color="#888888")
    ax.bar(x, ours, 0.26, label=f"crowd-chosen model ({runs[1]} runs)", color="#2a9d8f")
    ax.bar(x + 0.27, randomly, 0.26, label=f"random candidate ({runs[2]} runs)", color="#e9c46a")
    ax.set_xticks(x, names)
    ax.set_ylim(0, 1.35)
    ax.set_yticks([0, 0.2, 0.4, 0.6, 0.8, 1.0])
    ax.set_ylabel("share of grasp runs")
    ax.legend(fontsize=7, loc="upper center", ncol=2)
    ax.set_title("Grasping novel objects: the paper vs the simulation", fontsize=10)
    fig.tight_layout()
    fig.savefig(out_dir / "rates.png", dpi=110)
    plt.close(fig)
    written.append("rates.png")
    return written


# --------------------------------------------------------------------------- entry points


def grasp_experiment(
    seed: int = 0, quick: bool = True, *, out_dir: Path | None = None, mix: str = "paper"
) -> dict[str, Any]:
    """Seed 002 §IV's grasp experiment with the simulated crowd in process (no platform):
    ``{"paper": {...}, "ours": {...}, "difference": {...}, ...}`` (for ``reproduce
    seed002-grasp``)."""
    config = NovelConfig.small(seed) if quick else NovelConfig(seed=seed)
    config.mix = mix
    return run_pipeline(
        lambda world: LocalCrowd(world, mix=mix, seed=seed), config, out_dir=out_dir
    )


def run(ctx: ScenarioContext, config: NovelConfig | None = None) -> dict[str, Any]:
    """The scenario against the platform at ``ctx.base_url`` (see the module notes).

    ``ctx.accounts`` may give ``"requester"`` (``username``/``password``: the robot's
    owner, who approves in the admin) and ``"workers"`` (a list of accounts to log in
    with instead of signing up -- sign-up is throttled per address). ``config`` overrides
    the sizes ``ctx.quick`` picks (tests)."""
    if config is None:
        config = NovelConfig.small(ctx.seed) if ctx.quick else NovelConfig(seed=ctx.seed)
    requester = ctx.accounts.get("requester")
    reviewer = None
    if requester:
        reviewer = AdminReviewer(ctx.base_url, requester["username"], requester["password"])
        if not reviewer.ready:
            reviewer = None

    def factory(world: PictureWorld) -> Crowd:
        assert config is not None
        return PlatformCrowd(
            base_url=ctx.base_url,
            robot_token=ctx.robot_token,
            world=world,
            workers=max(3, ctx.workers),
            mix=config.mix,
            seed=ctx.seed,
            reviewer=reviewer,
            worker_accounts=ctx.accounts.get("workers", ()),
            progress=ctx.progress,
        )

    report = run_pipeline(factory, config, out_dir=ctx.out_dir, progress=ctx.progress)
    (ctx.out_dir / "novel_objects.json").write_text(
        json.dumps(report, indent=2, default=str) + "\n"
    )
    return report


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m robots.scenarios.novel_objects [--quick] [--seed S] [--mix M] [--out D]``:
    the grasp experiment with the simulated crowd in process (no platform; for the platform
    run use ``manage.py run_scenario novel-objects``)."""
    import argparse

    parser = argparse.ArgumentParser(description=DESCRIPTION)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--mix", choices=sorted(MIXES), default="paper")
    parser.add_argument("--out", type=Path, default=Path("var/scenarios/novel-objects-local"))
    args = parser.parse_args(argv)
    report = grasp_experiment(args.seed, args.quick, out_dir=args.out, mix=args.mix)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "report.json").write_text(json.dumps(report, indent=2, default=str) + "\n")
    ours, paper, base = report["ours"], report["paper"], report["random_model_baseline"]
    print(f"{'':<22}{'paper':>8}{'ours':>8}{'random model':>14}")
    for key in ("completed", "flawless"):
        value = ours[key]
        print(
            f"{key:<22}{paper[key]:>8.3f}{(value if value is not None else float('nan')):>8.3f}"
            f"{(base[key] if base[key] is not None else float('nan')):>14.3f}"
        )
    print(f"{'grasp runs':<22}{paper['runs']:>8}{ours['runs']:>8}{base['runs']:>14}")
    print(f"report and PNGs in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
