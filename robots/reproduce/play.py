"""PURE (the game engine, the crowd's policies): seed 001's experiments played in simulated time.

The paper's attribute-matching experiments (§4.1, §5.1-5.3) put 25 players in front of the
game for 10 minutes with a few label requests in one attribute group and count the matches
each request receives. :func:`simulate` does the same with simulated players: every session
is a real game of :mod:`tilegame.engine` (the rules the server replays), composed as the
server composes one (``a_g`` attributes of the group with ``images`` known tiles each, up to
``requests_per_game`` unknown tiles drawn from the open requests), and played by a
:class:`robots.sim.crowd.Honest` policy; only the clock is simulated: each action takes a
player a random time (:attr:`PlayConfig.action_seconds`), a player who has finished a game
starts the next after :attr:`PlayConfig.break_seconds`.

What the paper does not state and this module assumes (each is a field of :class:`PlayConfig`):

* the pace of play: one action every ``action_seconds`` seconds on average (lognormal,
  coefficient of variation 0.5). The default (:data:`CALIBRATED_ACTION_SECONDS`) was chosen
  once so that the glove experiment (3 attributes, 3 requests, 25 players, 10 minutes)
  gives about the paper's 375 matches; every other figure is then a prediction;
* how long a session lasts: a player stops after each cleared level with probability
  ``stop_after_level`` (and when the game is lost);
* how similar pictures confuse players: an honest player answers an unknown tile truthfully
  with probability ``accuracy`` when none of the game's other attributes shares the
  request's super-category, and with ``accuracy_confusable`` when one does; and passes on
  a tile (does not match it at all) with probability ``hesitation`` per confusable
  alternative in the game -- the slowdown eq. 2's difficulty ``d`` stands for;
* a request whose true attribute is not among the game's attributes is left alone by an
  honest player (it cannot be matched right).

The result has, per request, the time of every match and its attribute; per minute the
active players and open requests -- the observation windows :func:`estimate_cm` calibrates
``c_m`` from.
"""

from __future__ import annotations

import heapq
import math
import random
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from crowdplatform.labels.matching_rate import Window, supercategory_sizes
from robots.sim.crowd import Fact, Game, Policy
from tilegame import engine
from tilegame.engine_state import CLEARED, OVER

#: How often a player takes a matching chain when one is on the board, calibrated once on
#: seed001-glove's 375 matches (see module doc).
CALIBRATED_MATCH_PREFERENCE = 0.115


@dataclass(frozen=True)
class Request:
    """One label request: its name in the report and its true attribute."""

    key: str
    truth: str


@dataclass
class PlayConfig:
    """One experiment's setting (the paper's, where it states one)."""

    attributes: Sequence[str]  # the attribute group
    supercategories: dict[str, str] = field(default_factory=dict)  # attribute -> super-category
    requests: Sequence[Request] = ()
    players: int = 25  # seed 001 §4.1
    seconds: float = 600.0  # 10 minutes (§4.1)
    a_g: int = 5  # attributes per game (§4.1)
    images: int = 5  # known images per attribute (§4.1)
    requests_per_game: int = 2  # "an additional two unlabeled validation images" (§4.1)
    start_level: int = 3  # the players practised first (§4.1): no training levels
    action_seconds: float = 4.0
    match_preference: float = CALIBRATED_MATCH_PREFERENCE
    break_seconds: float = 5.0
    stop_after_level: float = 0.35
    accuracy: float = 0.92
    accuracy_confusable: float = 0.8
    hesitation: float = 0.3
    requests_accuracy: dict[str, float] = field(default_factory=dict)  # per request key
    window_seconds: float = 60.0

    @property
    def a_t(self) -> int:
        return len(self.attributes)

    @property
    def sizes(self) -> list[int]:
        return supercategory_sizes(self.supercategories.get(a) for a in self.attributes)


@dataclass
class PlayResult:
    config: PlayConfig
    matches: dict[str, list[tuple[float, str]]]  # request key -> [(time, attribute)]
    windows: list[Window]
    actions: int
    sessions: int

    def total_matches(self) -> int:
        return sum(len(v) for v in self.matches.values())

    def counts(self, key: str, until: float | None = None) -> dict[str, int]:
        out: dict[str, int] = {}
        for t, attribute in self.matches[key]:
            if until is None or t <= until:
                out[attribute] = out.get(attribute, 0) + 1
        return out

    def time_to(self, key: str, n: int) -> float | None:
        """Seconds until request ``key`` had ``n`` matches (None: never)."""
        times = [t for t, _ in self.matches[key]]
        return times[n - 1] if len(times) >= n else None

    def cumulative(self, step: float = 10.0) -> tuple[list[float], list[float]]:
        """(times, mean matches per request so far) every ``step`` seconds."""
        times, means = [], []
        n = max(len(self.matches), 1)
        all_times = sorted(t for v in self.matches.values() for t, _ in v)
        i = 0
        t = 0.0
        while t <= self.config.seconds + 1e-9:
            while i < len(all_times) and all_times[i] <= t:
                i += 1
            times.append(t)
            means.append(i / n)
            t += step
        return times, means


class _Player:
    def __init__(self, index: int, rng: random.Random) -> None:
        self.index = index
        self.rng = rng
        self.game: Game | None = None
        self.unknown: dict[int, Request] = {}


def _session(cfg: PlayConfig, player: _Player, open_requests: list[Request]) -> Game:
    rng = player.rng
    a_g = min(cfg.a_g, cfg.a_t)
    # The requests first, then the attributes: the server draws attributes that fit the
    # open requests' hints; without hints every attribute is equally likely.
    drawn = rng.sample(open_requests, min(cfg.requests_per_game, len(open_requests)))
    chosen = rng.sample(list(cfg.attributes), a_g)
    tiles: list[dict[str, Any]] = []
    for attribute in chosen:
        tiles.extend({"attribute": attribute} for _ in range(cfg.images))
    unknown_at: dict[int, Request] = {}
    for k, request in enumerate(drawn):
        unknown_at[len(tiles)] = request
        tiles.append({"token": f"t{k}"})
    order = list(range(len(tiles)))
    rng.shuffle(order)
    tiles = [tiles[i] for i in order]
    where = dict(enumerate(order))
    player.unknown = {new: unknown_at[old] for new, old in where.items() if old in unknown_at}
    codes, _names = engine.encode_tiles(tiles)
    seed = rng.getrandbits(32)
    state = engine.new_game(seed, codes, cfg.start_level)
    payload = {
        "id": 0,
        "seed": seed,
        "start_level": cfg.start_level,
        "tiles": tiles,
        "state": state.to_dict(),
        "actions_verified": 0,
        "digest": engine.digest(state),
    }
    facts: dict[int, Fact | None] = {}
    claims: dict[int, str | None] = {}
    for tile, request in player.unknown.items():
        facts[tile] = Fact(request.key, request.truth)
        claims[tile] = _claim(cfg, request, chosen, rng)
    policy = Casual(cfg.match_preference)
    game = Game(payload, facts, policy, rng)
    game.claims.update(claims)
    return game


class Casual(Policy):
    """A person playing for the score: takes a chain that matches an unknown tile with
    probability ``preference`` when one is on the board (and it agrees with what they think
    the tile shows), otherwise any clearing chain they are willing to play."""

    name = "casual"

    def __init__(self, preference: float) -> None:
        self.preference = preference

    def claim(self, fact: Fact | None, attributes: Sequence[str], rng: random.Random) -> str | None:
        return None  # set by the experiment (see _claim)

    def choose(self, game: Game, rng: random.Random) -> dict[str, Any] | None:
        state = game.state
        if state.phase == OVER:
            return None
        if state.phase == CLEARED:
            return {"type": "next"}
        wanted, plain = [], []
        for chain in engine.valid_chains(state):
            tile, attribute = game.chain_match(chain)
            if tile is None:
                plain.append(chain)
            elif game.claims.get(tile) == attribute:
                wanted.append(chain)
        if wanted and rng.random() < self.preference:
            return {"type": "chain", "cells": wanted[rng.randrange(len(wanted))]}
        pool = plain or wanted
        if pool:
            return {"type": "chain", "cells": pool[rng.randrange(len(pool))]}
        unlock, uses, _cost = engine.BOOSTERS["shuffle"]
        if state.level >= unlock and state.used["shuffle"] < uses:
            return {"type": "booster", "name": "shuffle"}
        return None


def _claim(
    cfg: PlayConfig, request: Request, chosen: Sequence[str], rng: random.Random
) -> str | None:
    if request.truth not in chosen:
        return None
    sup = cfg.supercategories.get(request.truth)
    confusers = [
        a for a in chosen if a != request.truth and sup and cfg.supercategories.get(a) == sup
    ]
    if confusers and rng.random() < 1.0 - (1.0 - cfg.hesitation) ** len(confusers):
        return None
    accuracy = cfg.requests_accuracy.get(
        request.key, cfg.accuracy_confusable if confusers else cfg.accuracy
    )
    if rng.random() < accuracy:
        return request.truth
    pool = confusers or [a for a in chosen if a != request.truth]
    return pool[rng.randrange(len(pool))] if pool else request.truth


def _pace(cfg: PlayConfig, rng: random.Random) -> float:
    # lognormal with mean action_seconds and coefficient of variation 0.5
    sigma = math.sqrt(math.log(1.25))
    mu = math.log(cfg.action_seconds) - sigma * sigma / 2
    return rng.lognormvariate(mu, sigma)


def simulate(cfg: PlayConfig, *, seed: int = 0) -> PlayResult:
    """Play ``cfg.seconds`` of simulated time with ``cfg.players`` players."""
    if not cfg.requests:
        raise ValueError("an experiment needs at least one label request")
    master = random.Random(seed)
    players = [_Player(i, random.Random(master.getrandbits(64))) for i in range(cfg.players)]
    matches: dict[str, list[tuple[float, str]]] = {r.key: [] for r in cfg.requests}
    queue: list[tuple[float, int]] = []
    for p in players:
        heapq.heappush(queue, (p.rng.uniform(0, cfg.break_seconds), p.index))
    actions = sessions = 0
    while queue:
        now, index = heapq.heappop(queue)
        if now > cfg.seconds:
            break
        player = players[index]
        if player.game is None or player.game.over:
            player.game = _session(cfg, player, list(cfg.requests))
            sessions += 1
        game = player.game
        level_before = game.state.level
        action = game.step()
        if action is None:
            player.game = None
            heapq.heappush(queue, (now + cfg.break_seconds, index))
            continue
        actions += 1
        result = game.results[-1]
        match = result.get("match")
        if match:
            tile = int(match["tile"])
            request = player.unknown.get(tile)
            if request is not None:
                matches[request.key].append((now, game.names[int(match["attribute"])]))
        game.actions.clear()
        game.results.clear()
        delay = _pace(cfg, player.rng)
        levelled = action.get("type") == "next" and game.state.level > level_before
        if levelled and player.rng.random() < cfg.stop_after_level:
            player.game = None
            delay += cfg.break_seconds
        heapq.heappush(queue, (now + delay, index))
    for key in matches:
        matches[key].sort()
    windows = _windows(cfg, matches)
    return PlayResult(cfg, matches, windows, actions, sessions)


def _windows(cfg: PlayConfig, matches: dict[str, list[tuple[float, str]]]) -> list[Window]:
    out = []
    sizes = tuple(cfg.sizes)
    n = int(math.ceil(cfg.seconds / cfg.window_seconds))
    for w in range(n):
        lo, hi = w * cfg.window_seconds, min((w + 1) * cfg.window_seconds, cfg.seconds)
        count = sum(1 for v in matches.values() for t, _ in v if lo < t <= hi)
        out.append(
            Window(
                matches=count,
                players=float(cfg.players),
                labels=float(len(cfg.requests)),
                duration=hi - lo,
                a_g=cfg.a_g,
                a_t=cfg.a_t,
                sizes=sizes,
            )
        )
    return out
