"""PURE of Django: the simulated crowd of :mod:`robots.sim.crowd` playing over real HTTP.

Every simulated person is a ``requests.Session`` that signs up through ``/accounts/signup/``
(the HTML form with its CSRF token), keeps the session cookie and sends the ``csrftoken``
cookie as ``X-CSRFToken`` on every POST, exactly as ``docs/protocols/proof-of-play.md``
asks of a third-party client. It creates sessions with ``POST /api/v1/game/sessions/``,
cuts the session's atlas into tiles to see what the unknown tiles show, plays with the
engine and sends Proof-of-Play batches to ``.../moves/`` at the pace the server allows
(the session's move budget: a token bucket of ``TILEGAME_ACTION_BURST`` actions refilled
at ``TILEGAME_ACTIONS_PER_SECOND``, which each player mirrors). The robot
posts its label requests and polls them with :class:`robots.client.Client`.

:func:`run_mix` runs one population mix against one attribute group:

1. sign-up of every account; a *warm-up* in which each account plays through the two
   training levels (new accounts see no unknown tiles before level 3) and so counts as
   an active player of the group;
2. the robot posts ``requests`` label requests with pictures whose truth the simulation
   drew (the ``eta_seconds`` of each answer is the API's prediction at request time);
3. everyone plays new sessions (a new account per session for the ``sybil`` population)
   until every request is accepted or ``max_seconds`` have passed; the robot polls.

It returns a JSON-ready dict: per request the truth, what the platform accepted and when,
and the ETA; per population the matches it made (right, wrong, on honeypots); the
summary and the issue's targets (:func:`robots.sim.crowd.summarise`, ``targets``).
:func:`write_report` writes it as JSON and a PNG plot.
"""

from __future__ import annotations

import io
import json
import random
import re
import secrets
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any
from urllib.parse import urljoin

import numpy as np
import numpy.typing as npt
import requests
from PIL import Image as PILImage

from robots.client import Client
from robots.sim.crowd import (
    WORKERS,
    Fact,
    Game,
    Rater,
    RingPlan,
    World,
    allocate,
    atlas_tiles,
    hit_targets,
    make_policy,
    picture,
    picture_png,
    summarise,
    targets,
)

__all__ = [
    "CrowdConfig",
    "HitConfig",
    "HitWorker",
    "Member",
    "Web",
    "run_hits",
    "run_mix",
    "write_report",
]

Progress = Callable[[str], None]


class Web:
    """A person's browser session on the platform (cookies, CSRF)."""

    def __init__(self, base_url: str, *, timeout: float = 30.0) -> None:
        self.base_url = base_url.rstrip("/")
        self.http = requests.Session()
        self.http.headers["Accept"] = "application/json, text/html"
        self.timeout = timeout

    def url(self, path: str) -> str:
        return (
            urljoin(self.base_url + "/", path.lstrip("/")) if not path.startswith("http") else path
        )

    def csrf(self) -> str:
        token = self.http.cookies.get("csrftoken")
        if token is None:
            self.http.get(self.url("/accounts/login/"), timeout=self.timeout)
            token = self.http.cookies.get("csrftoken", "")
        return str(token)

    def _form(self, path: str, fields: Mapping[str, str]) -> requests.Response:
        self.http.get(self.url(path), timeout=self.timeout)  # sets the csrftoken cookie
        data = {**fields, "csrfmiddlewaretoken": self.csrf()}
        return self.http.post(
            self.url(path), data=data, headers={"Referer": self.url(path)}, timeout=self.timeout
        )

    def signup(self, username: str, password: str) -> bool:
        """Sign up through the HTML form (and so be signed in); False when refused."""
        response = self._form(
            "/accounts/signup/",
            {
                "username": username,
                "email": "",
                "display_name": username,
                "password1": password,
                "password2": password,
            },
        )
        return response.ok and "sessionid" in self.http.cookies and "/signup/" not in response.url

    def login(self, username: str, password: str) -> bool:
        response = self._form("/accounts/login/", {"username": username, "password": password})
        return response.ok and "sessionid" in self.http.cookies and "/login/" not in response.url

    def form_post(self, path: str, fields: Mapping[str, str]) -> requests.Response:
        """POST an HTML form of a page already visited (the CSRF cookie is set)."""
        data = {**fields, "csrfmiddlewaretoken": self.csrf()}
        return self.http.post(
            self.url(path), data=data, headers={"Referer": self.url(path)}, timeout=self.timeout
        )

    def post(self, path: str, body: Mapping[str, Any]) -> tuple[int, Any]:
        response = self.http.post(
            self.url(path),
            json=dict(body),
            headers={"X-CSRFToken": self.csrf(), "Referer": self.url(path)},
            timeout=self.timeout,
        )
        return response.status_code, _json(response)

    def get(self, path: str) -> tuple[int, Any]:
        response = self.http.get(self.url(path), timeout=self.timeout)
        return response.status_code, _json(response)

    def image(self, url: str) -> npt.NDArray[np.uint8]:
        response = self.http.get(self.url(url), timeout=self.timeout)
        response.raise_for_status()
        with PILImage.open(io.BytesIO(response.content)) as img:
            return np.asarray(img.convert("RGB"), dtype=np.uint8)


def _json(response: requests.Response) -> Any:
    try:
        return response.json() if response.content else None
    except ValueError:
        return response.text


@dataclass
class CrowdConfig:
    """How one mix is run (the defaults are the platform's and the issue's numbers).

    ``burst`` and ``actions_per_second`` must be the server's ``TILEGAME_ACTION_BURST``
    and ``TILEGAME_ACTIONS_PER_SECOND``: players never send more than that allows.
    ``pace`` is the share of that rate a player uses: each player keeps its own copy of
    the session's token bucket (full at the start, refilled at ``pace`` x the rate, never
    above the burst, spent by every verified action), so it never sends more than the
    server's bucket holds.
    """

    players: int = 10
    mix: dict[str, float] = field(default_factory=lambda: {"honest": 1.0})
    bots: int = 0
    sybil_accounts: int = 5
    requests: int = 10
    seed: int = 0
    accuracy: float = 0.9
    ring_tasks: float = 0.2
    bot_target: str | None = None
    max_seconds: float = 300.0
    burst: int = 40
    actions_per_second: float = 3.0
    pace: float = 0.9
    batch: int = 6
    max_batch: int = 120
    session_actions: int = 150
    bot_session_actions: int = 60
    poll_seconds: float = 1.0
    picture_size: int = 96
    min_matches: int | None = None
    accept_confidence: float | None = None


@dataclass
class _Tally:
    sessions: int = 0
    actions: int = 0
    batches: int = 0
    matches_right: int = 0
    matches_wrong: int = 0
    honeypot_right: int = 0
    honeypot_wrong: int = 0
    unrecognised: int = 0
    refusals: dict[str, int] = field(default_factory=dict)

    def add(self, other: _Tally) -> None:
        for name in ("sessions", "actions", "batches", "matches_right", "matches_wrong"):
            setattr(self, name, getattr(self, name) + getattr(other, name))
        for name in ("honeypot_right", "honeypot_wrong", "unrecognised"):
            setattr(self, name, getattr(self, name) + getattr(other, name))
        for code, n in other.refusals.items():
            self.refusals[code] = self.refusals.get(code, 0) + n


class Member:
    """One simulated person (a ``sybil`` is one person behind several accounts)."""

    def __init__(
        self,
        kind: str,
        index: int,
        *,
        base_url: str,
        group: str,
        world: World,
        config: CrowdConfig,
        tag: str,
        ring: RingPlan,
    ) -> None:
        self.kind = kind
        self.index = index
        self.base_url = base_url
        self.group = group
        self.world = world
        self.config = config
        self.tag = tag
        self.policy = make_policy(
            kind, accuracy=config.accuracy, ring=ring, target=config.bot_target
        )
        self.rng = random.Random(f"{config.seed}:{tag}:{kind}:{index}")
        self.web: Web | None = None
        self.accounts = 0
        self.refused_signups = 0
        self.game: Game | None = None
        self.tokens = 0.0  # this player's copy of the session's move budget
        self.tokens_at = 0.0
        self.trained = False
        self.first_playing_id = 0
        self.tally = _Tally()

    @property
    def budget(self) -> int:
        bot = self.kind in ("bot", "sybil")
        return self.config.bot_session_actions if bot else self.config.session_actions

    def sign_up(self) -> bool:
        """A new account (and a fresh browser for it)."""
        web = Web(self.base_url)
        name = f"{self.tag}-{self.kind}{self.index}-{self.accounts}"
        if not web.signup(name, secrets.token_urlsafe(16)):
            self.refused_signups += 1
            return False
        self.web, self.accounts = web, self.accounts + 1
        return True

    def new_session(self) -> bool:
        fresh = self.kind == "sybil" and self.trained
        if fresh and self.accounts < self.config.sybil_accounts and not self.sign_up():
            return False
        if self.web is None:
            return False
        status, payload = self.web.post("/api/v1/game/sessions/", {"attribute_group": self.group})
        if status != 201:
            self.tally.refusals[f"session_{status}"] = (
                self.tally.refusals.get(f"session_{status}", 0) + 1
            )
            return False
        self.game = self._game(payload)
        self.tokens, self.tokens_at = float(self.config.burst), time.monotonic()
        self.tally.sessions += 1
        return True

    def _game(self, payload: Mapping[str, Any]) -> Game:
        assert self.web is not None
        facts: dict[int, Fact | None] = {}
        unknown = [i for i, tile in enumerate(payload["tiles"]) if "token" in tile]
        if unknown:
            atlas = payload["atlas"]
            sheet = self.web.image(atlas["url"])
            tiles = atlas_tiles(sheet, atlas["tile_size"], atlas["columns"], len(payload["tiles"]))
            facts = {i: self.world.recognise(tiles[i]) for i in unknown}
            seen = getattr(self.policy, "seen", None)
            if seen is not None:  # a bot remembers the pictures it was shown labelled
                for i, tile in enumerate(payload["tiles"]):
                    if "attribute" in tile and (fact := self.world.recognise(tiles[i])):
                        seen.add(fact.key)
        return Game(payload, facts, self.policy, self.rng)

    def needs_session(self, *, playing: bool) -> bool:
        """Start a new session: none yet, game over, its budget played, or (once the
        requests are out) one made before them (a session keeps the requests it was
        made with)."""
        game = self.game
        return (
            game is None
            or game.over
            or game.verified >= self.budget
            or (playing and game.id < self.first_playing_id)
        )

    def tick(self, now: float, *, playing: bool) -> bool:
        """Play and send what the pace allows; True when something was sent."""
        if self.web is None:
            return False
        if self.needs_session(playing=playing) and not self.new_session():
            return False
        game = self.game
        assert game is not None
        self.tokens = min(
            float(self.config.burst),
            self.tokens
            + self.config.actions_per_second * self.config.pace * max(now - self.tokens_at, 0.0),
        )
        self.tokens_at = now
        room = min(int(self.tokens) - 1, self.config.max_batch)
        if room < min(self.config.batch, self.config.burst - 1):
            return False
        if not game.play(room):
            self.game = None  # the policy leaves this session
            return False
        return self._submit(game)

    def _submit(self, game: Game) -> bool:
        assert self.web is not None
        matches = game.matches()
        status, body = self.web.post(f"/api/v1/game/sessions/{game.id}/moves/", game.body())
        self.tally.batches += 1
        if status == 200:
            self.tally.actions += len(game.actions)
            # spent; the refill while the request ran is not counted (the server's bucket
            # restarts when it records the batch)
            self.tokens, self.tokens_at = self.tokens - len(game.actions), time.monotonic()
            for tile, attribute in matches:
                fact = game.facts.get(tile)
                if fact is None:
                    self.tally.unrecognised += 1
                elif fact.kind == "ground_truth":
                    right = fact.attribute == attribute
                    self.tally.honeypot_right += right
                    self.tally.honeypot_wrong += not right
                else:
                    right = fact.attribute == attribute
                    self.tally.matches_right += right
                    self.tally.matches_wrong += not right
            game.confirm(int(body["actions_verified"]), str(body["digest"]))
            if int(body.get("player_level", 0)) >= 3:
                self.trained = True
            if body.get("status") != "active":
                self.game = None
            return True
        code = str(body.get("code", status)) if isinstance(body, dict) else str(status)
        self.tally.refusals[code] = self.tally.refusals.get(code, 0) + 1
        game.rollback()
        state, payload = self.web.get(f"/api/v1/game/sessions/{game.id}/")
        if state == 200 and payload.get("status") == "active":
            self.game = Game(payload, game.facts, self.policy, self.rng)
        else:
            self.game = None
        return True


def _seconds(start: str | None, end: str | None) -> float | None:
    if not start or not end:
        return None
    return (datetime.fromisoformat(end) - datetime.fromisoformat(start)).total_seconds()


FORWARD_FIELDS = ("rule", "aggregation", "accepted_by", "evidence", "players", "posterior")


def run_mix(
    *,
    base_url: str,
    robot_token: str,
    group: str,
    attributes: Sequence[str],
    world: World,
    config: CrowdConfig,
    name: str = "",
    tag: str | None = None,
    progress: Progress | None = None,
    before_requests: Callable[[], None] | None = None,
) -> dict[str, Any]:
    """Run one population mix against ``group`` (a playable platform group whose ground
    truth ``world`` knows) and return its report section (see the module docstring).
    ``before_requests`` is called once the crowd is trained, just before the robot posts
    its requests (e.g. the platform's periodic c_m re-estimation)."""
    tag = tag or f"sim{secrets.token_hex(3)}"
    say = progress or (lambda _text: None)
    ring = RingPlan(config.ring_tasks, config.seed)
    counts = allocate(config.mix, config.players)
    counts["bot"] = counts.get("bot", 0) + config.bots
    members = [
        Member(
            kind, i, base_url=base_url, group=group, world=world, config=config, tag=tag, ring=ring
        )
        for kind, n in counts.items()
        for i in range(n)
    ]
    t0 = time.monotonic()
    for k, member in enumerate(members):
        member.sign_up()
        say(f"{name}: signed up {k + 1}/{len(members)}")

    # warm-up: through the training levels, so that everyone is an active, trained player
    deadline = t0 + config.max_seconds
    while time.monotonic() < deadline and not all(m.trained or m.web is None for m in members):
        busy = False
        for member in members:
            if not member.trained:
                busy |= member.tick(time.monotonic(), playing=False)
        if not busy:
            time.sleep(0.05)
        say(f"{name}: warm-up, {sum(m.trained for m in members)}/{len(members)} trained")

    if before_requests is not None:
        before_requests()
    robot = Client(base_url, robot_token, timeout=30.0)
    rng = random.Random(f"{config.seed}:{tag}:requests")
    requested: dict[int, dict[str, Any]] = {}
    for j in range(config.requests):
        truth = attributes[rng.randrange(len(attributes))]
        seed = rng.randrange(2**62)
        image = robot.upload_image(io.BytesIO(picture_png(seed, config.picture_size)))
        extra: dict[str, Any] = {}
        if config.min_matches is not None:
            extra["min_matches"] = config.min_matches
        if config.accept_confidence is not None:
            extra["accept_confidence"] = config.accept_confidence
        answer = robot.request_label(
            attribute_group=group,
            bbox=[0, 0, config.picture_size, config.picture_size],
            image_id=image["id"],
            **extra,
        )
        fact = Fact(f"request:{answer['id']}", truth, "request")
        world.add(picture(seed, config.picture_size), fact)
        requested[int(answer["id"])] = {
            "id": int(answer["id"]),
            "truth": truth,
            "attacked": ring.attacks(fact) and counts.get("ring", 0) > 0,
            "eta": answer.get("eta_seconds"),
            "created_at": answer.get("created_at"),
        }
        say(f"{name}: requested {j + 1}/{config.requests}")
    last_id = 0
    for member in members:
        if member.game is not None:
            last_id = max(last_id, member.game.id)
    for member in members:
        member.first_playing_id = last_id + 1  # sessions from now on hold the requests

    latest: dict[int, dict[str, Any]] = {}
    polled = 0.0
    started = time.monotonic()
    deadline = started + config.max_seconds
    while True:
        now = time.monotonic()
        if now - polled >= config.poll_seconds:
            polled = now
            for label in robot.labels(attribute_group=group):
                if int(label["id"]) in requested:
                    latest[int(label["id"])] = label
            closed = sum(1 for lab in latest.values() if lab["status"] != "request")
            wrong = sum(
                1
                for i, lab in latest.items()
                if lab["status"] == "accepted" and lab.get("attribute") != requested[i]["truth"]
            )
            say(
                f"{name}: {closed}/{len(requested)} accepted ({wrong} wrong), "
                f"{sum(m.tally.actions for m in members)} actions, {now - started:.0f} s"
            )
            if closed == len(requested) or now >= deadline:
                break
        busy = False
        for member in members:
            busy |= member.tick(time.monotonic(), playing=True)
        if not busy:
            time.sleep(0.02)

    rows = []
    for label_id, info in requested.items():
        label = latest.get(label_id, {})
        row = {
            **info,
            "status": label.get("status", "request"),
            "attribute": label.get("attribute"),
            "confidence": label.get("confidence"),
            "matches": label.get("matches"),
            "counts": label.get("counts"),
            "accepted_at": label.get("accepted_at"),
            "seconds": _seconds(info.get("created_at"), label.get("accepted_at")),
        }
        row.update({k: label[k] for k in FORWARD_FIELDS if k in label})
        rows.append(row)
    by_kind: dict[str, _Tally] = {}
    for member in members:
        by_kind.setdefault(member.kind, _Tally()).add(member.tally)
    summary = summarise(rows)
    return {
        "mix": name,
        "group": group,
        "accounts": counts,
        "accounts_created": sum(m.accounts for m in members),
        "signups_refused": sum(m.refused_signups for m in members),
        "seconds": time.monotonic() - t0,
        "populations": {kind: asdict(t) for kind, t in by_kind.items()},
        "summary": summary,
        "targets": targets(summary, counts),
        "labels": rows,
    }


# --- HIT workers ---------------------------------------------------------------------------


@dataclass
class HitConfig:
    """A ``rate`` campaign the robot posts and the workers who answer it.

    Gold HITs are answered with every model's true rating; ``hits`` plain HITs and
    ``gold`` gold HITs of ``models`` models each; every worker may do every HIT.
    """

    workers: int = 20
    mix: dict[str, float] = field(
        default_factory=lambda: {"honest": 0.8, "sloppy": 0.1, "random": 0.1}
    )
    hits: int = 5
    gold: int = 25
    models: int = 10
    accuracy: float = 0.9
    seed: int = 0
    max_seconds: float = 300.0


_MODELS_SCRIPT = re.compile(
    r'<script id="rate-models" type="application/json">(.*?)</script>', re.S
)
_ASSIGNMENT_URL = re.compile(r"/hits/assignments/(\d+)/")
BLOCKED_TEXT = "does not accept your work"


def _grid(rng: random.Random) -> list[int]:
    cells = [0] * 81
    for i in rng.sample(range(81), rng.randint(4, 12)):
        cells[i] = rng.randint(1, 4)
    return cells


class HitWorker:
    """One simulated worker doing HITs through the worker pages (HTML forms, CSRF)."""

    def __init__(self, kind: str, index: int, *, base_url: str, config: HitConfig, tag: str):
        self.kind = kind
        self.rater = Rater(kind, config.accuracy)
        self.rng = random.Random(f"{config.seed}:{tag}:worker:{kind}:{index}")
        self.web = Web(base_url)
        self.name = f"{tag}-w{kind}{index}"
        self.answers = 0
        self.gold_answers = 0
        self.blocked = False
        self.gold_at_block: int | None = None
        self.done = not self.web.signup(self.name, secrets.token_urlsafe(16))
        self.signed_up = not self.done

    def work(self, campaign_id: int, truth: Mapping[str, int], gold_ids: set[str]) -> bool:
        """Accept the next HIT, answer it, submit; False when there is none (or blocked)."""
        if self.done:
            return False
        self.web.http.get(self.web.url("/hits/"), timeout=self.web.timeout)
        page = self.web.form_post(f"/hits/campaigns/{campaign_id}/accept-next/", {})
        found = _ASSIGNMENT_URL.search(page.url)
        models = _MODELS_SCRIPT.search(page.text)
        if found is None or models is None:
            self.done = True
            if BLOCKED_TEXT in page.text:
                self.blocked, self.gold_at_block = True, self.gold_answers
            return False
        ids = [str(m["id"]) for m in json.loads(models.group(1))]
        ratings = self.rater.rate({i: truth[i] for i in ids}, self.rng)
        answer = json.dumps({"ratings": ratings})
        self.web.form_post(f"/hits/assignments/{found.group(1)}/submit/", {"answer": answer})
        self.answers += 1
        self.gold_answers += int(bool(set(ids) & gold_ids))
        return True


def run_hits(
    *,
    base_url: str,
    robot_token: str,
    config: HitConfig,
    tag: str | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """The robot posts a ``rate`` campaign with gold; the workers answer until none is
    left for them or they are blocked. Returns per worker kind: accounts, answers, gold
    answers, how many were blocked and after how many gold answers, and the targets."""
    tag = tag or f"sim{secrets.token_hex(3)}"
    say = progress or (lambda _text: None)
    rng = random.Random(f"{config.seed}:{tag}:campaign")
    truth: dict[str, int] = {}

    def payload(prefix: str, k: int) -> dict[str, Any]:
        models = []
        for j in range(config.models):
            model_id = f"{prefix}{k}-{j}"
            truth[model_id] = rng.randint(1, 5)
            models.append({"id": model_id, "grid": _grid(rng)})
        return {"class_name": "house", "models": models}

    plain = [payload("m", k) for k in range(config.hits)]
    gold = [payload("g", k) for k in range(config.gold)]
    gold_ids = {m["id"] for p in gold for m in p["models"]}
    robot = Client(base_url, robot_token, timeout=60.0)
    counts = allocate(config.mix, config.workers)
    campaign = robot.create_campaign(
        kind="rate",
        title=f"Rate houses ({tag})",
        reward="0.05",
        assignments_per_hit=max(config.workers, 1),
        assignment_duration_seconds=600,
        lifetime_seconds=86400,
        auto_approval_delay_seconds=86400,
        payloads=plain,
        gold=[
            {"payload": p, "answer": {"ratings": {m["id"]: truth[m["id"]] for m in p["models"]}}}
            for p in gold
        ],
        publish=True,
    )
    workers = []
    for kind, n in counts.items():
        for i in range(n):
            workers.append(HitWorker(kind, i, base_url=base_url, config=config, tag=tag))
            say(f"HITs: signed up {len(workers)}/{config.workers}")
    t0 = time.monotonic()
    while time.monotonic() - t0 < config.max_seconds:
        busy = False
        for worker in workers:
            busy |= worker.work(int(campaign["id"]), truth, gold_ids)
        say(
            f"HITs: {sum(w.answers for w in workers)} answers, "
            f"{sum(w.blocked for w in workers)} blocked, {time.monotonic() - t0:.0f} s"
        )
        if not busy:
            break
    by_kind: dict[str, dict[str, Any]] = {}
    for kind in WORKERS:
        group = [w for w in workers if w.kind == kind]
        if not group:
            continue
        blocked_at = [w.gold_at_block for w in group if w.gold_at_block is not None]
        by_kind[kind] = {
            "accounts": sum(w.signed_up for w in group),
            "answers": sum(w.answers for w in group),
            "gold_answers": sum(w.gold_answers for w in group),
            "blocked": sum(w.blocked for w in group),
            "caught_within_20_gold": sum(1 for g in blocked_at if g <= 20),
            "gold_answers_at_block": blocked_at,
        }
    return {
        "campaign": int(campaign["id"]),
        "workers": by_kind,
        "hits": config.hits,
        "gold": config.gold,
        "seconds": time.monotonic() - t0,
        "targets": hit_targets(by_kind),
        "note": "gold HITs are served after every plain HIT (order is_gold, id)",
    }


def write_report(report: Mapping[str, Any], directory: Path, stem: str = "crowd") -> list[Path]:
    """Write ``report`` as ``<stem>.json`` and a plot ``<stem>.png`` under ``directory``:
    per mix, right / wrong / open requests, and actual time to acceptance against the
    ETA given at request time. Returns the paths written."""
    directory.mkdir(parents=True, exist_ok=True)
    out = directory / f"{stem}.json"
    out.write_text(json.dumps(report, indent=2, default=str) + "\n")
    paths = [out]
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # the JSON is the report; the plot is a view of it
        return paths
    mixes = list(report.get("mixes", []))
    hits = report.get("hits")
    fig, axes = plt.subplots(1, 3 if hits else 2, figsize=(17 if hits else 12, 4.8))
    bars, scatter = axes[0], axes[1]
    if hits:
        kinds = list(hits["workers"])
        blocked = [
            hits["workers"][k]["blocked"] / max(hits["workers"][k]["accounts"], 1) for k in kinds
        ]
        axes[2].bar(kinds, blocked, color=["#2a9d8f", "#e9c46a", "#e63946"][: len(kinds)])
        axes[2].set_ylim(0, 1.05)
        axes[2].set_ylabel("share of workers blocked")
        axes[2].set_title(f"Rate HITs: workers blocked ({hits['gold']} gold HITs)")
    names = [str(m["mix"]) for m in mixes]
    x = np.arange(len(mixes))
    right = [m["summary"]["accepted_right"] for m in mixes]
    wrong = [m["summary"]["accepted_wrong"] for m in mixes]
    still = [m["summary"]["open"] for m in mixes]
    bars.bar(x, right, color="#2a9d8f", label="right label accepted")
    bars.bar(x, wrong, bottom=right, color="#e63946", label="wrong label accepted")
    bars.bar(x, still, bottom=np.add(right, wrong), color="#bbbbbb", label="not accepted")
    bars.set_xticks(x, names, rotation=20, ha="right", fontsize=8)
    bars.set_ylabel("label requests")
    bars.set_title("Acceptance per population mix")
    fig.suptitle(f"Platform rule: {report.get('rule', 'unknown')}", fontsize=9)
    bars.legend(fontsize=8)
    lo, hi = np.inf, 0.0
    for k, mix in enumerate(mixes):
        pts = [
            (float(r["eta"]), float(r["seconds"]))
            for r in mix["labels"]
            if r.get("eta") and r.get("seconds") is not None
        ]
        if pts:
            eta, actual = zip(*pts, strict=True)
            scatter.scatter(eta, actual, s=18, label=names[k])
            lo, hi = min(lo, *eta, *actual), max(hi, *eta, *actual)
    if hi > 0:
        span = np.array([max(lo * 0.8, 1e-2), hi * 1.25])
        scatter.plot(span, span, "k--", lw=1, label="actual = ETA")
        scatter.fill_between(span, span * 0.8, span * 1.2, color="k", alpha=0.08, label="±20 %")
        scatter.set_xscale("log")
        scatter.set_yscale("log")
        scatter.legend(fontsize=7)
    scatter.set_xlabel("eta_seconds at request time (s)")
    scatter.set_ylabel("actual seconds to acceptance")
    scatter.set_title("Time to acceptance vs the API's ETA")
    fig.tight_layout()
    png = directory / f"{stem}.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    paths.append(png)
    return paths
