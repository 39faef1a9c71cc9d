"""PURE of Django: simulated people for the outline, group and grade HIT kinds (seed 002).

:mod:`robots.sim.crowd_http` has workers for the ``rate`` kind; these are their siblings
for the novel-object pipeline. A simulated person *sees* the picture the platform shows
(they fetch it like a browser) and recognises it in the simulation's ground truth
(:class:`PictureWorld`, keyed by the decoded pixels): the true visible masks of the
objects in a captured frame, the true object behind a masked crop, the true quality (IoU
with the real shape) of a candidate model's turntable. Their answers are that truth
degraded by one of three skills, drawn per submission with the shares of seed 002
Table I (:data:`MIXES`):

* outlines -- ``good``: the true mask's contour, simplified by 1 px, drawn about a pixel
  outside the object with ~0.7 px of hand jitter; ``minor``: a coarse polygon (3 px
  simplification, 2 px jitter) and one object left out when there are several; ``bad``:
  a box somewhere in the image (the "trivial spam" of §II-C);
* grouping -- ``good``: one bin per true object; ``minor``: one or two crops in a wrong
  bin; ``bad``: everything in one bin, or random bins;
* grading -- ``good``: ``1 + 9 (q - 0.25) / 0.6`` for quality ``q`` (IoU 0.25 looks bad,
  0.85 perfect) with sd 0.7 of noise; ``minor``: sd 2; ``bad``: uniform random grades.

:class:`GeometryWorker` does HITs of those kinds through the worker pages over HTTP
(accept next, read the task page's JSON, fetch the pictures, submit the answer form), as
:class:`robots.sim.crowd_http.HitWorker` does for ``rate``. :class:`AdminReviewer` is the
requester approving submitted work in the admin (the campaign list action "approve
selected", over all submitted assignments of one campaign).
"""

from __future__ import annotations

import io
import json
import math
import random
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from PIL import Image as PILImage

from crowdplatform.quality.geometry import PolygonError, validate_polygon
from robots.sim.crowd_http import Web

BoolArray = NDArray[np.bool_]

SKILLS = ("good", "minor", "bad")

#: Shares of good / minor-error / bad submissions per task (seed 002 Table I). "paper" is
#: without qualification tests; "qualified" with them (model evaluation had none in the
#: paper: its row is the unqualified one); "harsh" doubles the bad share of "paper".
MIXES: dict[str, dict[str, dict[str, float]]] = {
    "paper": {
        "outline": {"good": 0.7698, "minor": 0.0244, "bad": 0.2058},
        "group": {"good": 0.7795, "minor": 0.1181, "bad": 0.1024},
        "grade": {"good": 0.4699, "minor": 0.0904, "bad": 0.4398},
    },
    "qualified": {
        "outline": {"good": 1.0, "minor": 0.0, "bad": 0.0},
        "group": {"good": 0.9330, "minor": 0.0667, "bad": 0.0},
        "grade": {"good": 0.4699, "minor": 0.0904, "bad": 0.4398},
    },
    "harsh": {
        "outline": {"good": 0.5640, "minor": 0.0244, "bad": 0.4116},
        "group": {"good": 0.6771, "minor": 0.1181, "bad": 0.2048},
        "grade": {"good": 0.3, "minor": 0.1, "bad": 0.6},
    },
}


def draw_skill(mix: Mapping[str, float], rng: random.Random) -> str:
    """One of :data:`SKILLS` with the shares of ``mix``."""
    r, total = rng.random(), 0.0
    for skill in SKILLS:
        total += float(mix.get(skill, 0.0))
        if r < total:
            return skill
    return "good"


# --------------------------------------------------------------------------- the world


@dataclass
class PictureWorld:
    """What the simulation knows about every picture it shows people, by pixels key
    (:func:`robots.sim.novel.pixels_key`): ``scenes`` (frame → true masks by object),
    ``crops`` (crop → true object or None), ``models`` (first turntable frame → quality)."""

    scenes: dict[str, dict[int, BoolArray]] = field(default_factory=dict)
    crops: dict[str, int | None] = field(default_factory=dict)
    models: dict[str, float] = field(default_factory=dict)


# --------------------------------------------------------------------------- answers


def _polygon_of(mask: BoolArray, tolerance: float) -> NDArray[np.float64] | None:
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    contour = max(contours, key=cv2.contourArea)
    simple = cv2.approxPolyDP(contour, tolerance, True).reshape(-1, 2).astype(np.float64)
    if len(simple) < 3:
        return None
    return simple + 0.5  # pixel centres, continuous coordinates


def _offset(points: NDArray[np.float64], outward: float) -> NDArray[np.float64]:
    centre = points.mean(axis=0)
    direction = points - centre
    norm = np.maximum(np.linalg.norm(direction, axis=1, keepdims=True), 1e-9)
    moved: NDArray[np.float64] = points + outward * direction / norm
    return moved


def outline_polygon(
    mask: BoolArray,
    rng: random.Random,
    *,
    tolerance: float = 1.0,
    jitter: float = 0.7,
    outward: float = 1.0,
    width: int,
    height: int,
    min_area: float = 16.0,
) -> list[list[float]] | None:
    """A person's outline of ``mask``: a valid polygon (inside the image, simple, at least
    ``min_area``), or None when the object is too small to outline."""
    if int(mask.sum()) < min_area:
        return None
    base = _polygon_of(mask, tolerance)
    if base is None:
        return None
    np_rng = np.random.default_rng(rng.randrange(2**32))
    for attempt in range(6):
        scale = jitter * (0.5**attempt)
        points = _offset(base, outward) + np_rng.normal(0.0, scale, base.shape)
        points[:, 0] = np.clip(points[:, 0], 0.0, width)
        points[:, 1] = np.clip(points[:, 1], 0.0, height)
        try:
            checked = validate_polygon(points.round(2).tolist(), width, height, min_area=min_area)
        except PolygonError:
            continue
        return [[float(x), float(y)] for x, y in np.asarray(checked)]
    return None


def outline_answer(
    masks: Mapping[int, BoolArray],
    skill: str,
    rng: random.Random,
    *,
    width: int,
    height: int,
    min_area: float = 16.0,
) -> dict[str, Any]:
    """A worker's outline answer for a frame whose true masks are ``masks``."""
    polygons: list[dict[str, Any]] = []
    objects = sorted(masks)
    if skill == "bad":
        w, h = rng.uniform(8, width / 3), rng.uniform(8, height / 3)
        x, y = rng.uniform(0, width - w), rng.uniform(0, height - h)
        box = [[x, y], [x + w, y], [x + w, y + h], [x, y + h]]
        return {
            "polygons": [{"name": "thing", "points": [[round(a, 2), round(b, 2)] for a, b in box]}],
            "all_done": True,
        }
    if skill == "minor" and len(objects) > 1:
        objects.remove(rng.choice(objects))
    tolerance, jitter = (1.0, 0.7) if skill == "good" else (3.0, 2.0)
    for obj in objects:
        points = outline_polygon(
            masks[obj],
            rng,
            tolerance=tolerance,
            jitter=jitter,
            outward=rng.gauss(1.0, 0.4),
            width=width,
            height=height,
            min_area=min_area,
        )
        if points is not None:
            polygons.append({"name": f"object {obj + 1}", "points": points})
    if not polygons:  # nothing to outline: say so
        return {"polygons": [], "all_done": True}
    return {"polygons": polygons, "all_done": True}


def group_answer(
    crops: Sequence[tuple[str, int | None]], skill: str, rng: random.Random
) -> dict[str, Any]:
    """A worker's bins for crops ``(id, true object or None)``."""
    ids = [c for c, _ in crops]
    if skill == "bad":
        if rng.random() < 0.5:
            return {"bins": [ids]}
        k = rng.randint(2, max(2, min(6, len(ids))))
        bins: list[list[str]] = [[] for _ in range(k)]
        for c in ids:
            bins[rng.randrange(k)].append(c)
        return {"bins": [b for b in bins if b]}
    by_object: dict[Any, list[str]] = {}
    for c, obj in crops:
        by_object.setdefault(obj if obj is not None else f"?{c}", []).append(c)
    bins = [list(b) for b in by_object.values()]
    if skill == "minor" and len(bins) > 1:
        for _ in range(rng.randint(1, 2)):
            src = rng.choice([b for b in bins if b])
            item = src.pop(rng.randrange(len(src)))
            rng.choice([b for b in bins if b is not src]).append(item)
    return {"bins": [b for b in bins if b]}


def perceived_grade(quality: float) -> float:
    """The grade a careful person gives a model of IoU ``quality`` (1..10)."""
    return 1.0 + 9.0 * min(1.0, max(0.0, (quality - 0.25) / 0.6))


def grade_answer(
    items: Sequence[tuple[str, float]], skill: str, rng: random.Random
) -> dict[str, Any]:
    """A worker's grades for items ``(id, quality)``."""
    grades = {}
    for item, quality in items:
        if skill == "bad":
            grade = rng.randint(1, 10)
        else:
            noise = 0.7 if skill == "good" else 2.0
            grade = int(round(perceived_grade(quality) + rng.gauss(0.0, noise)))
        grades[item] = min(10, max(1, grade))
    return {"grades": grades}


# --------------------------------------------------------------------------- over HTTP


_SCRIPT = r'<script id="{}" type="application/json">(.*?)</script>'
_ASSIGNMENT_URL = re.compile(r"/hits/assignments/(\d+)/")
_OUTLINE_IMAGE = re.compile(r'<svg id="outline-svg".*?<image href="([^"]+)"', re.S)


def _script(page: str, name: str) -> Any:
    found = re.search(_SCRIPT.format(re.escape(name)), page, re.S)
    return json.loads(found.group(1)) if found else None


class GeometryWorker:
    """One simulated person doing outline, group and grade HITs through the worker pages."""

    def __init__(
        self,
        name: str,
        *,
        base_url: str,
        world: PictureWorld,
        mix: Mapping[str, Mapping[str, float]],
        seed: int,
        password: str | None = None,
        sign_up: bool = True,
    ) -> None:
        import secrets

        self.name = name
        self.web = Web(base_url)
        self.world = world
        self.mix = mix
        self.rng = random.Random(f"{seed}:{name}")
        self.password = password or secrets.token_urlsafe(16)
        self.ready = (
            self.web.signup(name, self.password) if sign_up else self.web.login(name, self.password)
        )
        self.answers: dict[str, dict[str, int]] = {}
        self.unknown_pictures = 0
        self.submitted = 0
        self.refused = 0
        self.stopped: set[int] = set()

    def _picture(self, url: str) -> NDArray[np.uint8]:
        from robots.sim.novel import pixels_key  # noqa: F401  (keeps the import local)

        response = self.web.http.get(self.web.url(url), timeout=self.web.timeout)
        response.raise_for_status()
        with PILImage.open(io.BytesIO(response.content)) as img:
            img.seek(0)
            return np.asarray(img.convert("RGB"), dtype=np.uint8)

    def _key(self, url: str) -> str:
        from robots.sim.novel import pixels_key

        return pixels_key(self._picture(url))

    def work(self, campaign_id: int, kind: str) -> bool:
        """Accept the next HIT of the campaign and submit an answer; False when there is
        none (or the platform refused this worker's answer: the worker stops there)."""
        if not self.ready or campaign_id in self.stopped:
            return False
        if "csrftoken" not in self.web.http.cookies:
            self.web.http.get(self.web.url("/hits/"), timeout=self.web.timeout)
        page = self.web.form_post(f"/hits/campaigns/{campaign_id}/accept-next/", {})
        found = _ASSIGNMENT_URL.search(page.url)
        if found is None:
            return False
        skill = draw_skill(self.mix[kind], self.rng)
        answer = self._answer(kind, page.text, skill)
        if answer is None:
            return False
        response = self.web.form_post(
            f"/hits/assignments/{found.group(1)}/submit/", {"answer": json.dumps(answer)}
        )
        tally = self.answers.setdefault(kind, dict.fromkeys(SKILLS, 0))
        if not response.ok:  # refused: stop here rather than meet the same HIT again
            self.refused += 1
            self.stopped.add(campaign_id)
            return False
        tally[skill] += 1
        self.submitted += 1
        return True

    def _answer(self, kind: str, page: str, skill: str) -> dict[str, Any] | None:
        if kind == "outline":
            match = _OUTLINE_IMAGE.search(page)
            size = re.search(r'data-width="(\d+)" data-height="(\d+)"', page)
            if match is None or size is None:
                return None
            width, height = int(size.group(1)), int(size.group(2))
            masks = self.world.scenes.get(self._key(match.group(1)))
            if masks is None:
                self.unknown_pictures += 1
                masks = {}
            return outline_answer(masks, skill, self.rng, width=width, height=height)
        if kind == "group":
            crops = _script(page, "group-crops") or []
            seen = []
            for crop in crops:
                key = self._key(crop["image_url"])
                if key not in self.world.crops:
                    self.unknown_pictures += 1
                seen.append((crop["id"], self.world.crops.get(key)))
            return group_answer(seen, skill, self.rng)
        if kind == "grade":
            items = _script(page, "grade-items") or []
            graded = []
            for item in items:
                key = self._key(item.get("url") or item.get("image_url") or "")
                if key not in self.world.models:
                    self.unknown_pictures += 1
                graded.append((item["id"], self.world.models.get(key, 0.0)))
            return grade_answer(graded, skill, self.rng)
        raise ValueError(f"unknown kind {kind!r}")


class AdminReviewer:
    """The requester approving work in the admin (a person at the review page)."""

    def __init__(self, base_url: str, username: str, password: str) -> None:
        self.web = Web(base_url)
        self.ready = self.web.login(username, password)

    def approve_campaign(self, campaign_id: int) -> bool:
        """Approve every submitted assignment of ``campaign_id`` (the changelist action
        over the filtered list, "select all")."""
        path = f"/admin/hits/assignment/?campaign={campaign_id}&status__exact=submitted"
        page = self.web.http.get(self.web.url(path), timeout=self.web.timeout)
        ids = re.findall(r'name="_selected_action" value="(\d+)"', page.text)
        if not ids:
            return False
        response = self.web.http.post(
            self.web.url(path),
            data={
                "action": "approve_selected",
                "select_across": "1",
                "index": "0",
                "_selected_action": ids,
                "csrfmiddlewaretoken": self.web.csrf(),
            },
            headers={"Referer": self.web.url(path)},
            timeout=self.web.timeout,
        )
        return bool(response.ok)


def shares(tallies: Sequence[Mapping[str, int]]) -> dict[str, float]:
    """Shares of good / minor / bad among summed tallies (the Table I row we produced)."""
    total = {s: sum(int(t.get(s, 0)) for t in tallies) for s in SKILLS}
    n = sum(total.values())
    return {s: (total[s] / n if n else math.nan) for s in SKILLS}
