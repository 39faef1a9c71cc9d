"""PURE of Django: seed 000's scenario (§V-A), all seven steps, over HTTP only.

The people and the robot each talk to the platform the way they would from outside:

* **the user** (``ctx.accounts["user"]``, a person who owns the robot client) signs in
  with the HTML log-in form and uses the imitation pages: builds a tree (the paper's
  example: fruit red, trunk yellow, leaves green) and names its parts (step 1), then
  follows ``/imitate/<id>/advance/`` (the page's own polling) while the robot works;
* **simulated HIT workers** sign up through ``/accounts/signup/`` and work on the worker
  pages: the build campaign the robot posted (step 2; they read the class and the part
  names off the task page and draw a model of that class with
  :func:`robots.sim.crowd_demos.draw_model`, in the named colours only), then the rate
  HITs (step 3; :class:`robots.sim.crowd.Rater` around a taste for complete, well
  filled models). The robot approves the answers (the platform does its review);
* **the robot** (``ctx.robot_token``, :class:`robots.client.Client`) claims its
  ``build_model`` jobs: the practice builds of crowd models first (their outcomes train
  its learned difficulty, step 4), then the model the user chose (step 7). Each is
  built by the MuJoCo arm (:class:`robots.sim.arm.BlockArm`), the chosen one rendered and
  uploaded (``/api/v1/images/``), and the outcome reported through the job API;
* the platform trains the goal model (fully specified answers only), infers the goal
  (step 5) and finds the three candidates (step 6); the simulated user picks one
  (``vd``, the closest to their own model: the paper's users rated it best at imitating,
  §V-D) and reads the outcome and the render back.

The report: the request's steps with their times, the campaigns, the goal model and its
held-out accuracy, the inferred goal, the three candidates, the choice, the build's
outcome and, from the platform's fit of the robot's build outcomes, the learned
difficulty against the hand-set d on held-out builds (log-loss, AUC). Files:
``candidates.png`` (the user's model and the three candidates drawn), ``built.png`` (the
arm's render of the built model, as the platform serves it back to the user) and
``imitation.png`` (the models, the render and the difficulty comparison in one figure).
"""

from __future__ import annotations

import html
import io
import json
import random
import re
import secrets
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robots.client import Client
from robots.scenarios.base import ScenarioContext
from robots.sim.crowd import Rater
from robots.sim.crowd_demos import CLASSES, WorkerStyle, draw_model
from robots.sim.crowd_http import Web

NAME = "imitation"
DESCRIPTION = (
    "Seed 000 §V-A: a user's model, a build campaign, rate HITs, the goal model, three "
    "candidates, the user's pick, and the MuJoCo arm building it"
)
#: run_scenario makes the scenario's user the owner of its robot (they teach their own robot).
ROBOT_OWNER = "user"

#: The user's model: the paper's "Tree" (fruit red, trunk yellow, leaves green).
TREE_ROWS = (
    ".........",
    "...GGG...",
    "..GGRGG..",
    "..GRGGG..",
    "...GGG...",
    "....Y....",
    "....Y....",
    "....Y....",
    ".........",
)
TREE_PARTS = ("fruit", "trunk", "leaves", "")
OPEN = ("collecting", "rating", "training", "building")
COLOUR_HEX = {0: "#ffffff", 1: "#d64541", 2: "#f2c230", 3: "#3a9d5d", 4: "#3b6fd6"}

_ASSIGNMENT_URL = re.compile(r"/hits/assignments/(\d+)/")
_HEADER = re.compile(r'<h2 class="kind-header">Build an? (.*?)</h2>', re.S)
_PART = re.compile(r'<span class="part-name" data-code="(\d)">(.*?)</span>', re.S)
_RATE_MODELS = re.compile(r'<script id="rate-models" type="application/json">(.*?)</script>', re.S)


class ScenarioFailed(RuntimeError):
    """The scenario could not go on (the message says where and why)."""


@dataclass(frozen=True)
class Sizes:
    demos_per_class: int
    distractors: int
    raters_per_hit: int
    practice_builds: int
    max_seconds: float


def sizes(ctx: ScenarioContext) -> Sizes:
    if ctx.quick:
        return Sizes(
            demos_per_class=5,
            distractors=2,
            raters_per_hit=1,
            practice_builds=10,
            max_seconds=120.0,
        )
    return Sizes(
        demos_per_class=20, distractors=8, raters_per_hit=3, practice_builds=60, max_seconds=1800.0
    )


def tree_grid() -> list[int]:
    codes = {".": 0, "R": 1, "Y": 2, "G": 3, "B": 4}
    return [codes[ch] for row in TREE_ROWS for ch in row]


# --------------------------------------------------------------------------- the crowd
def taste(grid: list[int]) -> int:
    """The simulated raters' true rating of a model (1..5): models that use several
    parts and fill a compact shape are liked, scattered or tiny ones are not."""
    cells = np.asarray(grid).reshape(9, 9)
    filled = cells > 0
    n = int(filled.sum())
    if n == 0:
        return 1
    rows, cols = np.nonzero(filled)
    box = (rows.max() - rows.min() + 1) * (cols.max() - cols.min() + 1)
    parts = len(set(cells[filled].tolist()))
    score = 0.45 * min(n / 16, 1.0) + 0.35 * (n / box) + 0.2 * min(parts / 3, 1.0)
    return int(np.clip(1 + round(4 * score), 1, 5))


class Worker:
    """A simulated HIT worker on the worker pages (HTML forms, CSRF), building and rating."""

    def __init__(self, index: int, *, base_url: str, seed: int, tag: str) -> None:
        self.rng = random.Random(f"{seed}:{tag}:imitation-worker:{index}")
        nrng = np.random.default_rng(self.rng.randrange(2**31))
        self.style = WorkerStyle(
            size=float(nrng.uniform(0.2, 0.9)),
            centred=float(nrng.uniform(0.2, 0.9)),
            sloppiness=float(nrng.uniform(0.0, 1.0)),
        )
        self.rater = Rater("honest", 0.85)
        self.web = Web(base_url)
        self.name = f"{tag}-iw{index}"
        self.signed_up = self.web.signup(self.name, secrets.token_urlsafe(16))
        self.builds = 0
        self.ratings = 0

    def _accept(self, campaign_id: int) -> tuple[str, str] | None:
        self.web.http.get(self.web.url("/hits/"), timeout=self.web.timeout)
        page = self.web.form_post(f"/hits/campaigns/{campaign_id}/accept-next/", {})
        found = _ASSIGNMENT_URL.search(page.url)
        return (found.group(1), page.text) if found else None

    def build(self, campaign_id: int) -> bool:
        """Do the next build HIT of the campaign; False when none is left for this worker."""
        got = self._accept(campaign_id)
        if got is None:
            return False
        assignment, page = got
        header = _HEADER.search(page)
        class_name = html.unescape(header.group(1)).strip().lower() if header else ""
        names = ["", "", "", ""]
        for code, name in _PART.findall(page):
            names[int(code) - 1] = html.unescape(name).strip()
        cells = self._draw(class_name, names)
        answer = json.dumps({"cells": cells, "title": "", "part_names": names})
        response = self.web.form_post(f"/hits/assignments/{assignment}/submit/", {"answer": answer})
        self.builds += int(response.ok)
        return True

    def _draw(self, class_name: str, names: list[str]) -> list[int]:
        """A model of the class in the colours the HIT names (others left out)."""
        nrng = np.random.default_rng(self.rng.randrange(2**31))
        for _ in range(20):
            if class_name in CLASSES:
                grid = draw_model(class_name, nrng, self.style).tolist()
            else:  # a class the drawing rules do not know: a blob per named colour
                grid = [0] * 81
                for code in [i + 1 for i, n in enumerate(names) if n]:
                    top, left = int(nrng.integers(0, 6)), int(nrng.integers(0, 6))
                    for r in range(top, top + 3):
                        for c in range(left, left + 3):
                            grid[r * 9 + c] = code
            cells = [int(c) if c and names[c - 1] else 0 for c in grid]
            if any(cells):
                return cells
        return [next(i + 1 for i, n in enumerate(names) if n)] + [0] * 80

    def rate(self, campaign_id: int) -> bool:
        """Do the next rate HIT of the campaign; False when none is left for this worker."""
        got = self._accept(campaign_id)
        if got is None:
            return False
        assignment, page = got
        found = _RATE_MODELS.search(page)
        if found is None:
            return False
        models = json.loads(html.unescape(found.group(1)))
        truth = {str(m["id"]): taste(m["grid"]) for m in models}
        answer = json.dumps({"ratings": self.rater.rate(truth, self.rng)})
        response = self.web.form_post(f"/hits/assignments/{assignment}/submit/", {"answer": answer})
        self.ratings += int(response.ok)
        return True


# --------------------------------------------------------------------------- the robot
class Robot:
    """The robot client: claims its build jobs and builds them with the MuJoCo arm."""

    def __init__(self, client: Client, *, seed: int) -> None:
        from robots.sim.arm import BlockArm  # MuJoCo: imported only when a robot is made

        self.client = client
        self.arm = BlockArm(seed=seed)
        self.builds: list[dict[str, Any]] = []
        self.render: bytes | None = None

    def work(self, *, limit: int = 4) -> int:
        """Claim and build up to ``limit`` pending build jobs; returns how many it built."""
        built = 0
        for _ in range(limit):
            job = self.client.claim_job(kinds=["build_model"], lease_seconds=600)
            if job is None:
                break
            self.build(job)
            built += 1
        return built

    def build(self, job: dict[str, Any]) -> dict[str, Any]:
        payload = job.get("payload") or {}
        self.client.report_progress(job, {"stage": "building"})
        started = time.perf_counter()
        report = self.arm.build(payload["grid"], seed=int(job["id"]))
        outcome = report.to_outcome()
        if payload.get("purpose") != "practice":
            self.render = self.arm.render_png(480, 360)
            image = self.client.upload_image(io.BytesIO(self.render))
            outcome["render_image_id"] = int(image["id"])
        finished = self.client.report_outcome(job, "done", outcome)
        self.builds.append(
            {
                "job": int(job["id"]),
                "purpose": payload.get("purpose", ""),
                "blocks": report.n_blocks,
                "success": report.success,
                "seconds": round(time.perf_counter() - started, 3),
            }
        )
        return finished

    def close(self) -> None:
        self.arm.close()


# --------------------------------------------------------------------------- the user
class User:
    """The robot's user on the imitation pages (a browser session)."""

    def __init__(self, base_url: str, username: str, password: str) -> None:
        self.web = Web(base_url)
        if not self.web.login(username, password):
            raise ScenarioFailed(f"the robot's user {username!r} could not log in")
        self.request_id: int | None = None

    def demonstrate(
        self,
        *,
        robot_id: int,
        grid: list[int],
        class_name: str,
        part_names: tuple[str, ...],
        sizes: Sizes,
    ) -> int:
        page = self.web.http.get(self.web.url("/imitate/"), timeout=self.web.timeout)
        if page.status_code == 403:
            raise ScenarioFailed("the user owns no robot client: /imitate/ refused them")
        fields = {
            "robot": str(robot_id),
            "class_name": class_name,
            "grid": json.dumps(grid),
            "demos_per_class": str(sizes.demos_per_class),
            "distractors": str(sizes.distractors),
            "raters_per_hit": str(sizes.raters_per_hit),
            "practice_builds": str(sizes.practice_builds),
            "builder": "robot",
        }
        for colour, name in zip(("red", "yellow", "green", "blue"), part_names, strict=True):
            fields[f"part_{colour}"] = name
        response = self.web.form_post("/imitate/", fields)
        found = re.search(r"/imitate/(\d+)/$", response.url)
        if found is None:
            raise ScenarioFailed(
                f"the imitation page refused the model ({response.status_code}): "
                f"{re.findall(r'form-error[^>]*>([^<]*)<', response.text)}"
            )
        self.request_id = int(found.group(1))
        return self.request_id

    def advance(self) -> dict[str, Any]:
        status, body = self.web.post(f"/imitate/{self.request_id}/advance/", {})
        if status != 200 or not isinstance(body, dict):
            raise ScenarioFailed(f"advance answered {status}: {body!r}"[:300])
        return body

    def state(self) -> dict[str, Any]:
        status, body = self.web.get(f"/imitate/{self.request_id}/state/")
        if status != 200 or not isinstance(body, dict):
            raise ScenarioFailed(f"state answered {status}")
        return body

    def choose(self, score: str) -> dict[str, Any]:
        self.web.http.get(self.web.url(f"/imitate/{self.request_id}/"), timeout=self.web.timeout)
        response = self.web.http.post(
            self.web.url(f"/imitate/{self.request_id}/choose/"),
            data={"score": score, "csrfmiddlewaretoken": self.web.csrf()},
            headers={"Accept": "application/json", "Referer": self.web.url("/imitate/")},
            timeout=self.web.timeout,
        )
        if response.status_code != 200:
            raise ScenarioFailed(f"choosing {score} answered {response.status_code}")
        result: dict[str, Any] = response.json()
        return result

    def render(self) -> bytes:
        response = self.web.http.get(
            self.web.url(f"/imitate/{self.request_id}/render.png"), timeout=self.web.timeout
        )
        if response.status_code != 200:
            raise ScenarioFailed(f"the render answered {response.status_code}")
        return bytes(response.content)


def pick(candidates: list[dict[str, Any]]) -> str:
    """The simulated user's choice: the candidate closest to their model (vd)."""
    scores = [c["score"] for c in candidates]
    return "vd" if "vd" in scores else scores[0]


# --------------------------------------------------------------------------- the run
def run(ctx: ScenarioContext) -> dict[str, Any]:
    sz = sizes(ctx)
    account = ctx.accounts.get("user") or {}
    if not account.get("username"):
        raise ScenarioFailed(
            "the imitation scenario needs ctx.accounts['user'] (the robot's owner)"
        )
    say = ctx.progress
    tag = f"im{secrets.token_hex(3)}"
    started = time.monotonic()
    deadline = started + sz.max_seconds
    timings: dict[str, float] = {}

    def mark(step: str) -> None:
        timings[step] = round(time.monotonic() - started, 2)

    client = Client(ctx.base_url, ctx.robot_token, timeout=60.0)
    me = client.me()
    robot_id = int(me["robot_client"]["id"])
    user = User(ctx.base_url, account["username"], account["password"])
    grid = tree_grid()
    request_id = user.demonstrate(
        robot_id=robot_id, grid=grid, class_name="tree", part_names=TREE_PARTS, sizes=sz
    )
    mark("1 demonstrated, 2 build campaign posted")
    say(f"imitation: request {request_id} posted its build campaign", 0.05)
    state = user.state()
    signed = [
        Worker(i, base_url=ctx.base_url, seed=ctx.seed, tag=tag) for i in range(max(1, ctx.workers))
    ]
    workers = [w for w in signed if w.signed_up]
    if not workers:
        raise ScenarioFailed(
            "no simulated worker could sign up (SIGNUP_LIMIT_PER_HOUR counts sign-ups per "
            "client address: raise it for a local run)"
        )
    robot = Robot(client, seed=ctx.seed)
    try:
        state = _crowd_phase(user, workers, "build", state, deadline, say)
        mark("3 answers approved, rate HITs posted")
        state = _crowd_phase(user, workers, "rate", state, deadline, say)
        mark("4 rated, training requested")
        while state["status"] == "training" and time.monotonic() < deadline:
            if robot.work(limit=4) == 0:
                time.sleep(0.2)
            state = user.advance()
            practice = state.get("practice") or {}
            say(
                f"imitation: training; practice builds {practice.get('finished', 0)}/"
                f"{practice.get('asked', 0)}",
                0.6,
            )
        if state["status"] != "choosing":
            raise ScenarioFailed(f"the request stopped at {state['status']}: {state['error']}")
        mark("5 goal inferred, 6 candidates found")
        candidates = state["candidates"]
        choice = pick(candidates)
        state = user.choose(choice)
        mark("6 the user chose")
        say(f"imitation: the user chose {choice}; the robot builds it", 0.8)
        while state["status"] == "building" and time.monotonic() < deadline:
            if robot.work(limit=1) == 0:
                time.sleep(0.2)
            state = user.advance()
        if state["status"] != "done":
            raise ScenarioFailed(f"the build did not finish: {state['status']} {state['error']}")
        mark("7 built")
        served = user.render()
    finally:
        robot.close()
    out = Path(ctx.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "built.png").write_bytes(served)
    files = ["built.png", *_write_figures(out, grid, candidates, choice, served, state)]
    outcome = (state.get("job") or {}).get("outcome") or {}
    report = {
        "scenario": NAME,
        "request": request_id,
        "status": state["status"],
        "steps": [{"n": s["n"], "title": s["title"], "state": s["state"]} for s in state["steps"]],
        "seconds": timings,
        "sizes": sz.__dict__,
        "workers": {
            "accounts": len(workers),
            "refused_sign_ups": len(signed) - len(workers),
            "builds": sum(w.builds for w in workers),
            "ratings": sum(w.ratings for w in workers),
        },
        "build_campaign": state["build_campaign"],
        "rate_campaign": state["rate_campaign"],
        "goal_model": state["goal_model"],
        "inferred": {
            "class": (state.get("inference") or {}).get("mpe", {}).get("class"),
            "parts": (state.get("inference") or {}).get("mpe", {}).get("parts"),
            "class_marginal": (state.get("inference") or {}).get("class"),
            "trained_on": (state.get("inference") or {}).get("trained_on"),
        },
        "candidates": [
            {
                k: c.get(k)
                for k in (
                    "score",
                    "key",
                    "difficulty",
                    "difficulty_source",
                    "satisfaction",
                    "ratings",
                    "visual_distance",
                    "scores",
                )
            }
            for c in candidates
        ],
        "chosen": choice,
        "job": {
            "id": (state.get("job") or {}).get("id"),
            "status": (state.get("job") or {}).get("status"),
        },
        "outcome": {
            k: outcome.get(k)
            for k in (
                "success",
                "n_blocks",
                "n_success",
                "max_displacement",
                "mean_displacement",
                "sim_time",
                "render_image_id",
            )
        },
        "render_served_matches_upload": robot.render == served,
        "robot_builds": robot.builds,
        "learned_difficulty": state.get("difficulty"),
        "files": files,
        "wall_seconds": round(time.monotonic() - started, 2),
    }
    say("imitation: done", 1.0)
    return report


def _crowd_phase(
    user: User, workers: list[Worker], phase: str, state: dict[str, Any], deadline: float, say: Any
) -> dict[str, Any]:
    """Workers build (or rate) until the robot has moved the request past the phase."""
    status = "collecting" if phase == "build" else "rating"
    key = "build_campaign" if phase == "build" else "rate_campaign"
    idle = 0
    while state["status"] == status and time.monotonic() < deadline:
        campaign_id = int(state[key]["id"])
        did = 0
        for w in workers:
            did += int(w.build(campaign_id) if phase == "build" else w.rate(campaign_id))
        state = user.advance()
        progress = (state.get(key) or {}).get("progress") or {}
        say(
            f"imitation: {phase} {progress.get('approved', 0)}/{progress.get('needed', 0)}",
            0.2 if phase == "build" else 0.4,
        )
        idle = idle + 1 if did == 0 else 0
        if idle >= 3:
            raise ScenarioFailed(
                f"no worker can do the {phase} HITs any more ({progress}); add workers"
            )
    if state["status"] == "failed":
        raise ScenarioFailed(f"the request failed: {state['error']}")
    return state


# --------------------------------------------------------------------------- figures
def _draw(ax: Any, grid: list[int], title: str) -> None:
    from matplotlib.colors import ListedColormap

    cmap = ListedColormap([COLOUR_HEX[i] for i in range(5)])
    ax.imshow(np.asarray(grid).reshape(9, 9), cmap=cmap, vmin=0, vmax=4)
    ax.set_xticks(np.arange(-0.5, 9, 1), minor=True)
    ax.set_yticks(np.arange(-0.5, 9, 1), minor=True)
    ax.grid(which="minor", color="#d5d9e3", linewidth=0.8)
    ax.tick_params(which="both", length=0, labelbottom=False, labelleft=False)
    ax.set_title(title, fontsize=9)


def _write_figures(
    out: Path,
    grid: list[int],
    candidates: list[dict[str, Any]],
    choice: str,
    render: bytes,
    state: dict[str, Any],
) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    labels = {"d": "d: easiest", "sd": "sd: best liked", "vd": "vd: closest"}
    fig, axes = plt.subplots(1, 4, figsize=(10, 2.8))
    _draw(axes[0], grid, "the user's model")
    for ax, c in zip(axes[1:], candidates, strict=False):
        mark = " (chosen)" if c["score"] == choice else ""
        _draw(ax, c["grid"], f"{labels.get(c['score'], c['score'])}{mark}\nd={c['difficulty']:.2f}")
    fig.tight_layout()
    fig.savefig(out / "candidates.png", dpi=110)
    plt.close(fig)

    fig = plt.figure(figsize=(11, 6))
    grid_spec = fig.add_gridspec(2, 4)
    _draw(fig.add_subplot(grid_spec[0, 0]), grid, "the user's model")
    for k, c in enumerate(candidates[:3]):
        mark = " (chosen)" if c["score"] == choice else ""
        _draw(fig.add_subplot(grid_spec[0, k + 1]), c["grid"], labels.get(c["score"], "") + mark)
    ax = fig.add_subplot(grid_spec[1, :2])
    ax.imshow(np.asarray(Image.open(io.BytesIO(render)).convert("RGB")))
    outcome = (state.get("job") or {}).get("outcome") or {}
    ax.set_title(
        f"built by the arm: {outcome.get('n_success')}/{outcome.get('n_blocks')} blocks in place",
        fontsize=9,
    )
    ax.axis("off")
    ax = fig.add_subplot(grid_spec[1, 2:])
    diff = state.get("difficulty") or {}
    names = ("learned", "hand_set", "constant")
    if diff:
        for i, metric in enumerate(("log_loss", "auc")):
            raw = [(diff.get(n) or {}).get(metric) for n in names]
            values = [np.nan if v is None else float(v) for v in raw]
            ax.bar(np.arange(3) + 0.38 * i, values, width=0.36, label=metric)
        ax.set_xticks(np.arange(3) + 0.19, ["learned", "hand-set d", "constant"])
        ax.legend(fontsize=8)
        ax.set_title(
            f"held-out builds ({diff.get('n_builds')} builds): "
            f"learned {'wins' if diff.get('wins') else 'does not win'}",
            fontsize=9,
        )
    else:
        ax.text(0.5, 0.5, "no learned difficulty (too few builds)", ha="center", va="center")
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(out / "imitation.png", dpi=110)
    plt.close(fig)
    return ["candidates.png", "imitation.png"]
