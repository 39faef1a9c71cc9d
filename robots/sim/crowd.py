"""PURE (numpy, Pillow, the game engine): a simulated crowd of players for the tile game.

The people of the crowd are *policies*: for a board state of :mod:`tilegame.engine` they
decide which chain to play. They play real Proof-of-Play games: :class:`Game` keeps the
engine state a client would keep, applies each chosen action with the engine, and builds
the ``{seed, start, actions, digest}`` batches that ``POST /api/v1/game/sessions/{id}/moves/``
verifies by replaying them. ``robots.sim.crowd_http`` drives them over HTTP;
``python manage.py simulate_crowd`` runs whole population mixes and writes a report.

What a player knows
-------------------
Unknown tiles carry opaque tokens. Like a person, a simulated player knows what an unknown
tile shows only by *looking at it*: the session's atlas is cut into tiles
(:func:`atlas_tiles`), each tile is reduced to a colour fingerprint (:func:`fingerprint`)
and looked up in the simulation's ground-truth table, the :class:`World` (the simulation
knows the true attribute of every picture because it drew them: the ground truth it
seeded and the label requests its robot posted). A tile the world does not recognise is
``None``: an honest player then avoids matching it.

Populations (:func:`make_policy`)
---------------------------------
``honest``   answers the truth with probability ``accuracy`` (default 0.9), else another
             attribute at random; looks for matches (they score a bonus).
``sloppy``   an honest player with accuracy 0.6 who plays whatever chain comes first to hand
             (no preference for matches).
``random``   a random clicker: any clearing chain, uniformly.
``same``     always claims one attribute (the first in alphabetical order, or a chosen one).
``ring``     a colluding ring: shares one wrong answer on the requests the ring attacks
             (:class:`RingPlan`: a fixed share of the requests, the same choice for every
             member), honest elsewhere.
``bot``      a scripted bot: legal moves only, claims a chosen wrong attribute for every
             unknown tile and matches as often as it can; by default it recognises the
             honeypots (ground-truth pictures it has seen as known tiles) and answers
             those truthfully, so its honeypot reliability stays high.
``sybil``    the same bot, but the driver gives it a fresh account for every session.

HIT workers (:class:`Rater`) answer the ``rate`` HITs (ten block models, 1..5 each):
``honest`` gives each model's true rating with probability ``accuracy`` (else one step
off), ``sloppy`` with 0.6 (else one or two steps off), ``random`` clicks any rating.

Every choice is drawn from a ``random.Random`` the caller passes, so a policy is
deterministic given its seed and the board.
"""

from __future__ import annotations

import hashlib
import io
import math
import random
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Final, Literal

import numpy as np
import numpy.typing as npt
from PIL import Image as PILImage

from tilegame import engine
from tilegame.engine_state import CLEARED, OVER

__all__ = [
    "POPULATIONS",
    "AlwaysSame",
    "Bot",
    "Fact",
    "Game",
    "Honest",
    "Policy",
    "RandomClicker",
    "Rater",
    "Ring",
    "RingPlan",
    "World",
    "allocate",
    "atlas_tiles",
    "fingerprint",
    "hit_targets",
    "make_policy",
    "parse_mix",
    "picture",
    "picture_png",
    "summarise",
    "targets",
]

Action = dict[str, Any]
Chain = list[list[int]]
FactKind = Literal["request", "ground_truth"]

POPULATIONS: Final = ("honest", "sloppy", "random", "same", "ring", "bot", "sybil")
WORKERS: Final = ("honest", "sloppy", "random")
FINGERPRINT_SIDE: Final = 8
PICTURE_BLOCKS: Final = 6


# --- pictures and recognition ------------------------------------------------------------


def picture(seed: int, size: int = 96) -> npt.NDArray[np.uint8]:
    """A distinctive synthetic picture: a ``PICTURE_BLOCKS`` x ``PICTURE_BLOCKS`` grid of
    random colours, shape ``(size, size, 3)``; the same ``seed`` gives the same pixels."""
    rng = np.random.default_rng(seed)
    blocks = rng.integers(0, 256, size=(PICTURE_BLOCKS, PICTURE_BLOCKS, 3), dtype=np.uint8)
    idx = (np.arange(size) * PICTURE_BLOCKS) // size
    out: npt.NDArray[np.uint8] = blocks[idx][:, idx]
    return out


def picture_png(seed: int, size: int = 96) -> bytes:
    """:func:`picture` encoded as PNG bytes (what the robot uploads)."""
    buffer = io.BytesIO()
    PILImage.fromarray(picture(seed, size), "RGB").save(buffer, format="PNG")
    return buffer.getvalue()


def fingerprint(pixels: npt.NDArray[np.uint8]) -> npt.NDArray[np.float64]:
    """What a glance keeps of a picture: its mean colours on an 8 x 8 grid.

    Parameters
    ----------
    pixels : ndarray of shape (h, w, 3), uint8
        An RGB picture (a tile cut from an atlas, or the original upload).

    Returns
    -------
    ndarray of shape (192,), float64
        Box-averaged colours, row-major, in 0..255.
    """
    image = PILImage.fromarray(np.ascontiguousarray(pixels[..., :3]), "RGB")
    small = image.resize((FINGERPRINT_SIDE, FINGERPRINT_SIDE), PILImage.Resampling.BOX)
    return np.asarray(small, dtype=np.float64).reshape(-1)


def atlas_tiles(
    atlas: npt.NDArray[np.uint8], tile_size: int, columns: int, count: int
) -> list[npt.NDArray[np.uint8]]:
    """The ``count`` tiles of a session atlas (tile ``i`` at column ``i % columns``, row
    ``i // columns``), each of shape ``(tile_size, tile_size, 3)``."""
    out = []
    for i in range(count):
        x, y = (i % columns) * tile_size, (i // columns) * tile_size
        out.append(atlas[y : y + tile_size, x : x + tile_size, :3])
    return out


@dataclass(frozen=True)
class Fact:
    """What a picture truly shows, as the simulation knows it.

    Attributes
    ----------
    key : str
        Identifies the picture in the report (``"request:<id>"``, ``"gt:<n>"``).
    attribute : str
        Its true attribute.
    kind : {"request", "ground_truth"}
        A label request the simulation's robot posted, or seeded ground truth.
    """

    key: str
    attribute: str
    kind: FactKind = "request"


class World:
    """The simulation's ground-truth table: picture fingerprints and what they show.

    Parameters
    ----------
    tolerance : float, default 12.0
        Largest mean absolute colour difference (0..255) at which a tile is recognised
        as a known picture; the nearest picture wins.
    """

    def __init__(self, tolerance: float = 12.0) -> None:
        self.tolerance = tolerance
        self._prints: list[npt.NDArray[np.float64]] = []
        self._facts: list[Fact] = []
        self._matrix: npt.NDArray[np.float64] | None = None

    def __len__(self) -> int:
        return len(self._facts)

    def add(self, pixels: npt.NDArray[np.uint8], fact: Fact) -> None:
        """Remember that ``pixels`` (shape (h, w, 3)) shows ``fact``."""
        self._prints.append(fingerprint(pixels))
        self._facts.append(fact)
        self._matrix = None

    @property
    def facts(self) -> list[Fact]:
        return list(self._facts)

    def recognise(self, pixels: npt.NDArray[np.uint8]) -> Fact | None:
        """The fact of the picture nearest to ``pixels``, or None beyond ``tolerance``."""
        if not self._facts:
            return None
        if self._matrix is None:
            self._matrix = np.stack(self._prints)
        distance = np.abs(self._matrix - fingerprint(pixels)[None, :]).mean(axis=1)
        best = int(np.argmin(distance))
        return self._facts[best] if distance[best] <= self.tolerance else None


# --- policies ----------------------------------------------------------------------------


class Policy:
    """A player's way of playing: what it claims an unknown tile shows, and which chain.

    Subclasses override :meth:`claim` (and :meth:`choose` for a different chain choice).
    ``prefers_matches``: among the chains the player is willing to play, those that
    match an unknown tile are taken first.
    """

    name = "policy"
    prefers_matches = True

    def claim(self, fact: Fact | None, attributes: Sequence[str], rng: random.Random) -> str | None:
        """The attribute this player will match the tile with (None: leave it alone)."""
        raise NotImplementedError

    def choose(self, game: Game, rng: random.Random) -> Action | None:
        """The next action on ``game`` (None: the player leaves the session).

        Cleared level: ``next``. Otherwise one of the clearing 3-cell chains
        (:func:`tilegame.engine.valid_chains`): chains whose unknown tile would be matched
        with an attribute the player does not claim for it are never played; wanted
        matches first when ``prefers_matches``, else any allowed chain. With no allowed
        chain, a shuffle booster when one is left, else None.
        """
        state = game.state
        if state.phase == OVER:
            return None
        if state.phase == CLEARED:
            return {"type": "next"}
        wanted: list[Chain] = []
        plain: list[Chain] = []
        for chain in engine.valid_chains(state):
            tile, attribute = game.chain_match(chain)
            if tile is None:
                plain.append(chain)
            elif game.claims.get(tile) == attribute:
                wanted.append(chain)
        pool = wanted if (wanted and self.prefers_matches) else wanted + plain
        if pool:
            return {"type": "chain", "cells": pool[rng.randrange(len(pool))]}
        unlock, uses, _cost = engine.BOOSTERS["shuffle"]
        if state.level >= unlock and state.used["shuffle"] < uses:
            return {"type": "booster", "name": "shuffle"}
        return None


@dataclass
class Honest(Policy):
    """Answers the truth with probability ``accuracy``, else another attribute at random."""

    accuracy: float = 0.9
    prefers_matches: bool = True
    name: str = "honest"

    def claim(self, fact: Fact | None, attributes: Sequence[str], rng: random.Random) -> str | None:
        if fact is None or fact.attribute not in attributes:
            return None
        if rng.random() < self.accuracy:
            return fact.attribute
        others = [a for a in attributes if a != fact.attribute]
        return others[rng.randrange(len(others))] if others else fact.attribute


class RandomClicker(Policy):
    """Plays any clearing chain, uniformly at random, whatever it matches."""

    name = "random"

    def claim(self, fact: Fact | None, attributes: Sequence[str], rng: random.Random) -> str | None:
        return attributes[rng.randrange(len(attributes))] if attributes else None

    def choose(self, game: Game, rng: random.Random) -> Action | None:
        state = game.state
        if state.phase == OVER:
            return None
        if state.phase == CLEARED:
            return {"type": "next"}
        chains = engine.valid_chains(state)
        return {"type": "chain", "cells": chains[rng.randrange(len(chains))]} if chains else None


@dataclass
class AlwaysSame(Policy):
    """Claims ``attribute`` (default: the session's first) for every unknown tile."""

    attribute: str | None = None
    name: str = "same"

    def claim(self, fact: Fact | None, attributes: Sequence[str], rng: random.Random) -> str | None:
        if self.attribute in attributes:
            return self.attribute
        return min(attributes) if attributes else None  # the same whatever the tile order


def _stable(*parts: object) -> int:
    """A deterministic 64-bit integer of ``parts`` (Python's ``hash`` is salted)."""
    text = ":".join(map(str, parts)).encode()
    return int.from_bytes(hashlib.sha256(text).digest()[:8], "big")


@dataclass(frozen=True)
class RingPlan:
    """What a colluding ring agreed on: which requests it attacks and its shared answer.

    A request is attacked when a hash of ``(seed, key)`` falls in the first ``fraction``
    of the range; the shared wrong answer is drawn from the same hash, so every member
    gives the same one without talking to the others.
    """

    fraction: float = 0.2
    seed: int = 0

    def attacks(self, fact: Fact | None) -> bool:
        if fact is None or fact.kind != "request":
            return False
        return _stable(self.seed, "attack", fact.key) < self.fraction * 2.0**64

    def answer(self, fact: Fact, attributes: Sequence[str]) -> str | None:
        wrong = [a for a in attributes if a != fact.attribute]
        return wrong[_stable(self.seed, "answer", fact.key) % len(wrong)] if wrong else None


@dataclass
class Ring(Policy):
    """A ring member: the ring's shared wrong answer on attacked requests, else honest."""

    plan: RingPlan = field(default_factory=RingPlan)
    accuracy: float = 0.9
    name: str = "ring"

    def claim(self, fact: Fact | None, attributes: Sequence[str], rng: random.Random) -> str | None:
        if fact is not None and self.plan.attacks(fact):
            return self.plan.answer(fact, attributes)
        return Honest(self.accuracy).claim(fact, attributes, rng)


@dataclass
class Bot(Policy):
    """A scripted bot: legal moves only, a chosen wrong attribute for every unknown tile.

    Parameters
    ----------
    target : str or None
        The attribute it claims (when that is the truth, the next attribute in
        alphabetical order instead, so the claim is always wrong where the truth is
        known; None: always the next one after the truth). Every session and every
        account of a bot gives the same claim for the same picture.
    honeypot_aware : bool, default True
        Answers a ground-truth picture truthfully when it has *seen it as a known tile*
        before (in any session of the person behind the bot: ``seen`` holds their keys, the
        driver adds every known tile it recognises), so its honeypot reliability stays high
        while it poisons requests -- as long as honeypots are pictures also shown as known.
        A picture it has never seen labelled gets the same wrong claim as a request.
    """

    target: str | None = None
    honeypot_aware: bool = True
    name: str = "bot"
    seen: set[str] = field(default_factory=set)

    def claim(self, fact: Fact | None, attributes: Sequence[str], rng: random.Random) -> str | None:
        if not attributes:
            return None
        ordered = sorted(attributes)  # sessions list attributes in tile order: not stable
        if fact is None:
            return self.target if self.target in attributes else ordered[0]
        if fact.kind == "ground_truth" and self.honeypot_aware and fact.key in self.seen:
            return fact.attribute if fact.attribute in attributes else None
        if self.target in attributes and self.target != fact.attribute:
            return self.target
        if fact.attribute not in attributes:
            return ordered[0]
        return ordered[(ordered.index(fact.attribute) + 1) % len(ordered)]


def make_policy(
    kind: str,
    *,
    accuracy: float = 0.9,
    ring: RingPlan | None = None,
    target: str | None = None,
) -> Policy:
    """The policy of a population name (see the module docstring)."""
    if kind == "honest":
        return Honest(accuracy)
    if kind == "sloppy":
        return Honest(0.6, prefers_matches=False, name="sloppy")
    if kind == "random":
        return RandomClicker()
    if kind == "same":
        return AlwaysSame(target)
    if kind == "ring":
        return Ring(ring or RingPlan(), accuracy)
    if kind in ("bot", "sybil"):
        return Bot(target, name=kind)
    raise ValueError(f"unknown population {kind!r}; choose from {', '.join(POPULATIONS)}")


def parse_mix(text: str, populations: Sequence[str] = POPULATIONS) -> dict[str, float]:
    """``"honest=0.8,bot=0.2"`` as ``{"honest": 0.8, "bot": 0.2}`` (shares, normalised)."""
    shares: dict[str, float] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, _, value = part.partition("=")
        name = name.strip()
        if name not in populations:
            raise ValueError(f"unknown population {name!r}; choose from {', '.join(populations)}")
        share = float(value) if value.strip() else 1.0
        if not math.isfinite(share) or share < 0:
            raise ValueError(f"share of {name!r} must be a number >= 0")
        shares[name] = shares.get(name, 0.0) + share
    total = sum(shares.values())
    if total <= 0:
        raise ValueError("a mix needs at least one population with a positive share")
    return {name: share / total for name, share in shares.items()}


def allocate(shares: Mapping[str, float], n: int) -> dict[str, int]:
    """``n`` accounts split by ``shares`` (largest remainder; ties in the given order)."""
    exact = {name: share * n for name, share in shares.items()}
    counts = {name: int(math.floor(v)) for name, v in exact.items()}
    rest = n - sum(counts.values())
    order = sorted(exact, key=lambda k: -(exact[k] - counts[k]))
    for name in order[:rest]:
        counts[name] += 1
    return counts


# --- HIT workers ---------------------------------------------------------------------------


@dataclass
class Rater:
    """A worker answering ``rate`` HITs (ratings 1..5 of each model of the HIT).

    Parameters
    ----------
    kind : {"honest", "sloppy", "random"}
    accuracy : float
        Per model, the chance of giving its true rating (honest; sloppy uses 0.6).
    """

    kind: str = "honest"
    accuracy: float = 0.9

    def __post_init__(self) -> None:
        if self.kind not in WORKERS:
            raise ValueError(f"unknown worker {self.kind!r}; choose from {', '.join(WORKERS)}")

    def rate(self, truth: Mapping[str, int], rng: random.Random) -> dict[str, int]:
        """Ratings of the models ``truth`` maps (model id -> true rating 1..5)."""
        out: dict[str, int] = {}
        for model_id, true in truth.items():
            if self.kind == "random":
                value = rng.randint(1, 5)
            else:
                accuracy, spread = (self.accuracy, 1) if self.kind == "honest" else (0.6, 2)
                value = true
                if rng.random() >= accuracy:
                    step = rng.randint(1, spread) * rng.choice((-1, 1))
                    value = true + step if 1 <= true + step <= 5 else true - step
            out[model_id] = min(5, max(1, value))
        return out


def hit_targets(workers: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The issue's HIT targets from per-kind worker results (``accounts``, ``blocked``,
    ``caught_within_20_gold``): honest workers blocked <= 0.5 %, >= 95 % of random clickers
    caught within 20 gold answers."""
    out: list[dict[str, Any]] = []
    honest = workers.get("honest")
    if honest and honest["accounts"]:
        share = honest["blocked"] / honest["accounts"]
        out.append(
            {
                "name": "honest workers blocked",
                "value": share,
                "goal": "<= 0.005",
                "met": share <= 0.005,
            }
        )
    clickers = workers.get("random")
    if clickers and clickers["accounts"]:
        share = clickers["caught_within_20_gold"] / clickers["accounts"]
        out.append(
            {
                "name": "random clickers caught within 20 gold answers",
                "value": share,
                "goal": ">= 0.95",
                "met": share >= 0.95,
            }
        )
    return out


# --- one Proof-of-Play game --------------------------------------------------------------


class Game:
    """One session as its client plays it: engine state, action log, what the player sees.

    Parameters
    ----------
    payload : mapping
        The session payload of ``POST /api/v1/game/sessions/`` (``id``, ``seed``,
        ``start_level``, ``tiles``, ``state``, ``actions_verified``, ``digest``).
    facts : mapping of tile index to Fact or None
        What the player recognises each *unknown* tile to be.
    policy : Policy
        Decides the claims (drawn once per tile, here) and the moves.
    rng : random.Random
        Every draw of this game.
    """

    def __init__(
        self,
        payload: Mapping[str, Any],
        facts: Mapping[int, Fact | None],
        policy: Policy,
        rng: random.Random,
    ) -> None:
        self.id = int(payload["id"])
        self.seed = int(payload["seed"])
        self.start_level = int(payload["start_level"])
        self.codes, self.names = engine.encode_tiles(list(payload["tiles"]))
        self.facts = dict(facts)
        self.policy = policy
        self.rng = rng
        self.state = engine.state_from_json(engine.canonical_json(payload["state"]))
        self.verified = int(payload["actions_verified"])
        self.base = self.state.copy()  # the verified state (replay batches from here)
        if engine.digest(self.state) != payload["digest"]:
            raise ValueError("the session's state does not give its digest: engines differ")
        self.actions: list[Action] = []  # actions after the verified ones, not yet sent
        self.results: list[dict[str, Any]] = []
        self.claims: dict[int, str | None] = {}
        for tile, code in enumerate(self.codes):
            if code == engine.UNKNOWN:
                self.claims[tile] = policy.claim(self.facts.get(tile), self.names, rng)

    def chain_match(self, chain: Chain) -> tuple[int | None, str | None]:
        """The unknown tile a clearing ``chain`` would match and the attribute it would get
        (``(None, None)`` for a chain of known tiles only)."""
        board, codes = self.state.board, self.codes
        tile: int | None = None
        attribute: str | None = None
        for c, r in chain:
            t = board[r * engine.COLS + c]
            if codes[t] == engine.UNKNOWN:
                tile = t
            else:
                attribute = self.names[codes[t]]
        return (tile, attribute) if tile is not None else (None, None)

    def step(self) -> Action | None:
        """Let the policy choose one action and apply it with the engine (None: it stops)."""
        action = self.policy.choose(self, self.rng)
        if action is None:
            return None
        result = engine.apply(self.state, action)  # raises ReplayError: a policy bug
        self.actions.append(action)
        self.results.append(dict(result))
        return action

    def play(self, n: int) -> int:
        """Up to ``n`` actions; returns how many were played."""
        done = 0
        while done < n and self.step() is not None:
            done += 1
        return done

    @property
    def over(self) -> bool:
        return self.state.phase == OVER

    def body(self) -> dict[str, Any]:
        """The Proof-of-Play batch of the actions not yet verified."""
        return {
            "seed": self.seed,
            "start": self.verified,
            "actions": list(self.actions),
            "digest": engine.digest(self.state),
        }

    def matches(self) -> list[tuple[int, str]]:
        """``(tile, attribute)`` of every match among the pending actions."""
        out = []
        for result in self.results:
            match = result.get("match")
            if match:
                out.append((int(match["tile"]), self.names[int(match["attribute"])]))
        return out

    def confirm(self, actions_verified: int, digest: str) -> None:
        """The server verified the pending batch: it becomes the verified state."""
        if actions_verified != self.verified + len(self.actions) or digest != engine.digest(
            self.state
        ):
            raise ValueError("the server verified something other than this batch")
        self.verified = actions_verified
        self.base = self.state.copy()
        self.actions, self.results = [], []

    def rollback(self) -> None:
        """Drop the pending actions (the batch was refused): back to the verified state."""
        self.state = self.base.copy()
        self.actions, self.results = [], []


# --- the report ----------------------------------------------------------------------------


def _quantile(values: Sequence[float], q: float) -> float | None:
    return float(np.quantile(np.asarray(values, dtype=np.float64), q)) if values else None


def summarise(labels: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """Counts and timing of one mix's label requests.

    Parameters
    ----------
    labels : iterable of mappings
        One per request: ``truth``, ``status`` (``accepted`` when the platform accepted
        it), ``attribute`` (the accepted or leading attribute), ``attacked`` (a ring's
        target), ``seconds`` (request to acceptance, or None) and ``eta`` (the API's
        ``eta_seconds`` at request time, or None).

    Returns
    -------
    dict
        ``requests``, ``accepted_right``, ``accepted_wrong``, ``open``,
        ``wrong_share`` (wrong acceptances / requests), ``accuracy`` (right / accepted,
        None without acceptances), the same for ``attacked`` requests, and the
        ``actual_over_eta`` ratios with their ``median`` and ``p90``.
    """
    rows = list(labels)

    def counts(subset: list[Mapping[str, Any]]) -> dict[str, Any]:
        accepted = [r for r in subset if r["status"] == "accepted"]
        right = sum(1 for r in accepted if r["attribute"] == r["truth"])
        return {
            "requests": len(subset),
            "accepted_right": right,
            "accepted_wrong": len(accepted) - right,
            "open": len(subset) - len(accepted),
            "wrong_share": (len(accepted) - right) / len(subset) if subset else 0.0,
            "accuracy": right / len(accepted) if accepted else None,
        }

    out = counts(rows)
    out["attacked"] = counts([r for r in rows if r.get("attacked")])
    ratios = [
        float(r["seconds"]) / float(r["eta"])
        for r in rows
        if r["status"] == "accepted" and r.get("seconds") is not None and r.get("eta")
    ]
    seconds = [float(r["seconds"]) for r in rows if r.get("seconds") is not None]
    out["seconds_to_accept"] = {"median": _quantile(seconds, 0.5), "p90": _quantile(seconds, 0.9)}
    out["actual_over_eta"] = {
        "ratios": ratios,
        "median": _quantile(ratios, 0.5),
        "p90": _quantile(ratios, 0.9),
        "without_eta": sum(1 for r in rows if r["status"] == "accepted" and not r.get("eta")),
    }
    return out


def targets(summary: Mapping[str, Any], accounts: Mapping[str, int]) -> list[dict[str, Any]]:
    """The issue's targets that apply to a mix, each ``{name, value, goal, met}``.

    Which apply follows from the accounts: bots or sybils without honest players, bots
    among honest players, a ring; the ETA target applies whenever labels were accepted.
    """
    out: list[dict[str, Any]] = []
    attackers = accounts.get("bot", 0) + accounts.get("sybil", 0)
    honest = accounts.get("honest", 0)

    def add(name: str, value: float | None, goal: str, met: bool | None) -> None:
        out.append({"name": name, "value": value, "goal": goal, "met": met})

    if attackers and not honest:
        value = float(summary["accepted_wrong"])
        add("bots alone: wrong labels accepted", value, "== 0", value == 0)
    elif attackers:
        value = float(summary["wrong_share"])
        add(
            "bots among honest players: wrong acceptances / labels", value, "<= 0.01", value <= 0.01
        )
    if accounts.get("ring", 0):
        overall, attacked = summary["accuracy"], summary["attacked"]["accuracy"]
        add(
            "ring: accuracy overall",
            overall,
            ">= 0.98",
            None if overall is None else overall >= 0.98,
        )
        add(
            "ring: accuracy on attacked requests",
            attacked,
            ">= 0.96",
            None if attacked is None else attacked >= 0.96,
        )
    ratio = summary["actual_over_eta"]
    if ratio["median"] is not None:
        add(
            "median actual / ETA",
            ratio["median"],
            "within 0.8 .. 1.2",
            0.8 <= ratio["median"] <= 1.2,
        )
        add("90th percentile actual / ETA", ratio["p90"], "<= 2", ratio["p90"] <= 2.0)
    return out
