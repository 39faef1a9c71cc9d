"""PURE of Django: what the bottle and glove scenarios share.

* :class:`Crowd` -- simulated players (:class:`robots.sim.crowd_http.Member`) that sign up,
  train through the game's first levels, then play the real game over HTTP in a thread
  while the robot works, so the robot's label requests get answered the way people
  answer them (a person playing ``/play/`` in a browser at the same time counts alike);
* :class:`JobInbox` -- the robot's ``ask``/``poll`` pair on the platform: ``ask`` posts a
  label request through the SDK with an ``on_accept_job``, ``poll`` claims the robot's
  jobs of that kind from the queue (the platform created them when the labels were
  accepted) and reads the answer from the job's payload; :meth:`JobInbox.finish` reports
  what the robot did as the job's outcome;
* :func:`tile_like` -- a crop as the game's atlas shows it (the players recognise tiles).
"""

from __future__ import annotations

import io
import random
import secrets
import threading
import time
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import asdict
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image as PILImage

from robots.client import Client, CrowdPlatformError
from robots.sim.crowd import Fact, RingPlan, World
from robots.sim.crowd_http import CrowdConfig, Member, Web

Progress = Callable[[str, "float | None"], None]


def tile_like(image: NDArray[np.uint8], box: Sequence[int], size: int = 128) -> NDArray[np.uint8]:
    """The box of ``image`` as a game tile: scaled to fit a ``size`` square (small boxes
    enlarged), centred on white, as ``tilegame.atlas.tile_fit`` draws it."""
    x, y, w, h = (int(v) for v in box)
    region = PILImage.fromarray(np.ascontiguousarray(image[y : y + h, x : x + w, :3]), "RGB")
    scale = size / max(w, h)
    fitted = (max(1, round(w * scale)), max(1, round(h * scale)))
    region = region.resize(fitted, PILImage.Resampling.LANCZOS)
    tile = PILImage.new("RGB", (size, size), "white")
    tile.paste(region, ((size - fitted[0]) // 2, (size - fitted[1]) // 2))
    return np.asarray(tile, dtype=np.uint8)


def decode_png(data: bytes) -> NDArray[np.uint8]:
    with PILImage.open(io.BytesIO(data)) as image:
        return np.asarray(image.convert("RGB"), dtype=np.uint8)


def _silent(message: str, fraction: float | None = None) -> None:
    return None


class LockedWorld(World):
    """A :class:`World` the robot adds to while the players' thread reads it."""

    def __init__(self, tolerance: float = 12.0) -> None:
        super().__init__(tolerance)
        self._lock = threading.Lock()

    def add(self, pixels: NDArray[np.uint8], fact: Fact) -> None:
        with self._lock:
            super().add(pixels, fact)

    def recognise(self, pixels: NDArray[np.uint8]) -> Fact | None:
        with self._lock:
            return super().recognise(pixels)


class Player(Member):
    """A simulated player that logs in to a prepared account when it has one (the
    platform allows ``SIGNUP_LIMIT_PER_HOUR`` sign-ups per address, and a returning
    player keeps its level) and signs up through the form otherwise."""

    login: dict[str, str] | None = None

    def sign_up(self) -> bool:
        if self.login is None or self.accounts:
            return super().sign_up()
        web = Web(self.base_url)
        if not web.login(self.login["username"], self.login["password"]):
            self.refused_signups += 1
            return super().sign_up()
        self.web, self.accounts = web, self.accounts + 1
        return True


class Crowd:
    """``players`` honest simulated players of ``group`` (see the module docstring),
    right with probability ``accuracy`` (default 0.98: above the platform's default
    share threshold of 0.95; at 0.95 a label whose first matches hold an error hovers
    just under the threshold however many matches it gets).

    ``burst`` and ``actions_per_second`` must be the server's ``TILEGAME_ACTION_BURST``
    and ``TILEGAME_ACTIONS_PER_SECOND``: the players never play faster than it allows.
    ``logins`` (``[{"username", "password"}, ...]``, e.g. ``ctx.accounts["players"]``)
    are accounts the players log in to, in order; players beyond them sign up.
    """

    def __init__(
        self,
        base_url: str,
        group: str,
        world: World,
        *,
        players: int,
        seed: int = 0,
        accuracy: float = 0.98,
        burst: int = 40,
        actions_per_second: float = 3.0,
        logins: Sequence[Mapping[str, str]] = (),
        progress: Progress | None = None,
    ) -> None:
        self.config = CrowdConfig(
            players=players,
            seed=seed,
            accuracy=accuracy,
            burst=burst,
            actions_per_second=actions_per_second,
            requests=0,
        )
        self.tag = f"scn{secrets.token_hex(3)}"
        ring = RingPlan(0.0, seed)
        self.members: list[Player] = []
        for i in range(players):
            member = Player(
                "honest",
                i,
                base_url=base_url,
                group=group,
                world=world,
                config=self.config,
                tag=self.tag,
                ring=ring,
            )
            if i < len(logins):
                member.login = dict(logins[i])
            self.members.append(member)
        self.progress: Progress = progress or _silent
        self.errors: list[str] = []
        self.warm_up_seconds = 0.0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def warm_up(self, max_seconds: float = 120.0) -> float:
        """Sign everyone up and play until each is past the training levels; returns the
        wall seconds it took."""
        start = time.monotonic()
        for k, member in enumerate(self.members):
            member.sign_up()
            self.progress(f"players: signed up {k + 1}/{len(self.members)}", None)
        deadline = start + max_seconds
        while time.monotonic() < deadline and not all(
            m.trained or m.web is None for m in self.members
        ):
            busy = False
            for member in self.members:
                if not member.trained:
                    busy |= member.tick(time.monotonic(), playing=False)
            if not busy:
                time.sleep(0.05)
            trained = sum(m.trained for m in self.members)
            self.progress(f"players: warm-up, {trained}/{len(self.members)} trained", None)
        self.warm_up_seconds = time.monotonic() - start
        return self.warm_up_seconds

    def announce(self) -> None:
        """New requests are out: every player's next session is made after now (a session
        keeps the requests it was made with)."""
        newest = max((m.game.id for m in self.members if m.game is not None), default=0)
        for member in self.members:
            member.first_playing_id = max(member.first_playing_id, newest + 1)

    def start(self) -> None:
        if not self.members or self._thread is not None:
            return
        self._thread = threading.Thread(target=self._play, name="scenario-crowd", daemon=True)
        self._thread.start()

    def _play(self) -> None:
        while not self._stop.is_set():
            busy = False
            for member in self.members:
                try:
                    busy |= member.tick(time.monotonic(), playing=True)
                except Exception as exc:  # noqa: BLE001 (a player's error ends no scenario)
                    self.errors.append(f"{type(exc).__name__}: {exc}"[:200])
                    member.game = None
            if not busy:
                self._stop.wait(0.02)

    def stop(self) -> None:
        """Stop playing and close every player's connections (no keep-alive request
        thread is left waiting on the server)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=30)
            self._thread = None
        for member in self.members:
            if member.web is not None:
                member.web.http.close()

    def stats(self) -> dict[str, Any]:
        tallies = [asdict(m.tally) for m in self.members]
        total: dict[str, Any] = {}
        for tally in tallies:
            for key, value in tally.items():
                if isinstance(value, int):
                    total[key] = total.get(key, 0) + value
        return {
            "players": len(self.members),
            "trained": sum(m.trained for m in self.members),
            "warm_up_s": round(self.warm_up_seconds, 2),
            "logged_in": sum(m.login is not None and m.refused_signups == 0 for m in self.members),
            "signups_refused": sum(m.refused_signups for m in self.members),
            "errors": self.errors[:5],
            **total,
        }


class JobInbox:
    """The robot's ``ask``/``poll`` on the platform, answered through robot jobs.

    Parameters
    ----------
    client : robots.client.Client
    group : str
        The attribute group asked about.
    kind : str
        The job kind the label's acceptance dispatches (``sort_bottle``, ``grasp_object``).
    describe : callable ``() -> dict``
        The job payload of the object being asked about (e.g. ``{"bottle": "bottle3"}``).
    before_ask : callable ``(image_png, box) -> None``, optional
        Called before each request is posted (the simulation shows its players the
        picture first, so no session can hold a request its players do not know).
    on_ask : callable ``(label_id, image_png, box) -> None``, optional
        Called after each request is posted.
    request_options : mapping
        Passed to ``request_label`` (``min_matches``, ``accept_confidence``, ``hints``).
    claim_every : float
        Wall seconds between two claims while nothing new came in.
    """

    def __init__(
        self,
        client: Client,
        group: str,
        kind: str,
        *,
        describe: Callable[[], dict[str, Any]],
        before_ask: Callable[[bytes, Sequence[int]], None] | None = None,
        on_ask: Callable[[int, bytes, Sequence[int]], None] | None = None,
        request_options: Mapping[str, Any] | None = None,
        claim_every: float = 0.5,
        lease_seconds: int = 900,
    ) -> None:
        self.client = client
        self.group = group
        self.kind = kind
        self.describe = describe
        self.before_ask = before_ask
        self.on_ask = on_ask
        self.request_options = dict(request_options or {})
        self.claim_every = claim_every
        self.lease_seconds = lease_seconds
        self.asked_at: dict[int, float] = {}
        self.answered_at: dict[int, float] = {}
        self.answers: dict[int, str] = {}
        self.jobs: dict[int, dict[str, Any]] = {}
        self.payloads: dict[int, dict[str, Any]] = {}
        self.claims = 0
        self._last_claim = 0.0
        self._rng = random.Random(0)

    def ask(self, image_png: bytes, box: Sequence[int]) -> Hashable:
        payload = self.describe()
        if self.before_ask is not None:
            self.before_ask(image_png, box)
        created = unavailable_retried(
            lambda: self.client.request_label(
                attribute_group=self.group,
                bbox=list(box),
                image=_named(image_png),
                on_accept_job={"kind": self.kind, "payload": payload},
                **self.request_options,
            )
        )
        label_id = int(created["id"])
        self.asked_at[label_id] = time.monotonic()
        self.payloads[label_id] = payload
        if self.on_ask is not None:
            self.on_ask(label_id, image_png, box)
        return label_id

    def poll(self, ticket: Hashable) -> str | None:
        assert isinstance(ticket, int)
        if ticket not in self.answers and time.monotonic() - self._last_claim >= self.claim_every:
            self.claim()
        return self.answers.get(ticket)

    def claim(self) -> int:
        """Claim every pending job of :attr:`kind`; returns how many came."""
        self._last_claim = time.monotonic()
        jobs = unavailable_retried(
            lambda: self.client.claim_jobs(
                limit=20, kinds=[self.kind], lease_seconds=self.lease_seconds
            )
        )
        self.claims += 1
        for job in jobs:
            label = (job.get("payload") or {}).get("label") or {}
            label_id = label.get("id")
            if not isinstance(label_id, int) or label_id not in self.asked_at:
                # not one of this run's requests: nothing this robot will act on now
                self.client.report_outcome(job, "failed", {"reason": "not asked in this run"})
                continue
            self.jobs[label_id] = job
            self.answers[label_id] = str(label.get("attribute"))
            self.answered_at[label_id] = time.monotonic()
        return len(jobs)

    def finish(self, ticket: int, outcome: Mapping[str, Any], *, ok: bool = True) -> None:
        """Report what the robot did with the answer of ``ticket`` as its job's outcome."""
        job = self.jobs.get(ticket)
        if job is not None:
            status = "done" if ok else "failed"
            unavailable_retried(lambda: self.client.report_outcome(job, status, dict(outcome)))

    def withdraw_open(self) -> int:
        """Withdraw the requests that got no answer (the robot guessed them meanwhile)."""
        withdrawn = 0
        for label_id in self.asked_at:
            if label_id in self.answers:
                continue
            try:
                self.client.withdraw_label(label_id)
                withdrawn += 1
            except CrowdPlatformError:  # accepted meanwhile: its job waits in the queue
                pass
        return withdrawn

    def wait_seconds(self) -> list[float]:
        """Wall seconds from each answered request to its job being claimed."""
        return [self.answered_at[i] - self.asked_at[i] for i in self.answered_at]


def unavailable_retried(call: Callable[[], Any], attempts: int = 6) -> Any:
    """``call()``, again after a short pause while the platform answers 503 (its
    database briefly unavailable: nothing was stored, so the call is safe to repeat)."""
    for attempt in range(attempts):
        try:
            return call()
        except CrowdPlatformError as exc:
            if exc.status != 503 or attempt == attempts - 1:
                raise
            wait = exc.payload.get("retry_after", 1) if isinstance(exc.payload, dict) else 1
            time.sleep(min(float(wait), 2.0))
    raise AssertionError("unreachable")  # pragma: no cover


def _named(data: bytes) -> io.BytesIO:
    upload = io.BytesIO(data)
    upload.name = "robot-view.png"
    return upload


def player_logins(accounts: Mapping[str, Any]) -> list[dict[str, str]]:
    """The prepared player accounts the command put in ``ctx.accounts["players"]``."""
    return [dict(a) for a in accounts.get("players") or []]


def game_pace(accounts: Mapping[str, Any]) -> tuple[int, float]:
    """The server's burst and actions per second, as the command put them in
    ``ctx.accounts["game"]`` (the platform's defaults otherwise)."""
    game = accounts.get("game") or {}
    return int(game.get("burst", 40)), float(game.get("actions_per_second", 3.0))


def save_png(path: Any, image: NDArray[np.uint8]) -> None:
    PILImage.fromarray(np.ascontiguousarray(image)).save(path, format="PNG")


def plt_or_none() -> Any:
    """``matplotlib.pyplot`` on the Agg backend, or None when matplotlib is missing."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # the JSON is the report; plots are a view of it
        return None
    return plt
