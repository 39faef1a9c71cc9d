"""Write the shared game vectors ``tests/vectors/*.json`` from ``tilegame/engine.py``.

Each vector records a seed, a tile set and a start level, the initial state (full) and its
digest, a list of legal actions with the result and state digest after each one, the final
state (full), and ``illegal``: actions that must be refused with a given ``ReplayError``
code after the first ``after`` actions. Scenario moves are chosen by a small deterministic
bot (Python's ``random.Random`` with a fixed seed picks among the engine's own chains); the
game itself only ever draws from the engine's generator.

    python tools/make_vectors.py           # (re)write the vectors
    python tools/make_vectors.py --check   # exit 1 if a vector on disk differs
"""

from __future__ import annotations

import argparse
import hashlib
import json
import random
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tilegame import engine  # noqa: E402

OUT = ROOT / "tests" / "vectors"
# A default session: 5 attributes x 5 images, 2 label requests and a honeypot (all unknown).
TILES = [a for a in range(5) for _ in range(5)] + [-1, -1, -1]


def chain_action(cells: list[list[int]]) -> dict[str, Any]:
    return {"type": "chain", "cells": cells}


def triples(state: engine.GameState) -> list[list[list[int]]]:
    """Every 3-cell path a-m-b on the board (a < b), clearing or not."""
    out = []
    for m in range(engine.CELLS):
        nb = [
            n
            for n in range(engine.CELLS)
            if n != m and max(abs(n % 8 - m % 8), abs(n // 8 - m // 8)) == 1
        ]
        for x, a in enumerate(nb):
            for b in nb[x + 1 :]:
                out.append([[i % 8, i // 8] for i in (a, m, b)])
    return out


def outcome(state: engine.GameState, action: dict[str, Any]) -> engine.ActionResult:
    return engine.apply(state.copy(), action)


def pick(state: engine.GameState, rng: random.Random, want: str) -> dict[str, Any]:
    """A chain of the wanted kind: clear, long, match, or a player-error reason."""
    if want == "long":
        return chain_action(longest_chain(state))
    options = []
    for cells in triples(state):
        r = outcome(state, chain_action(cells))
        got = "match" if r["match"] else ("clear" if r["ok"] else r["reason"])
        if got == want or (want == "clear" and got == "clear"):
            options.append(cells)
    if not options:
        raise LookupError(want)
    return chain_action(rng.choice(options))


def longest_chain(state: engine.GameState) -> list[list[int]]:
    """A long clearing chain of known tiles of one attribute (depth-first, capped at 7)."""
    codes = [state.tiles[t] for t in state.board]
    best: list[int] = []

    def grow(path: list[int]) -> None:
        nonlocal best
        if len(path) > len(best):
            best = list(path)
        if len(best) >= 7:
            return
        p = path[-1]
        for n in range(engine.CELLS):
            if (
                n not in path
                and max(abs(n % 8 - p % 8), abs(n // 8 - p // 8)) == 1
                and codes[n] == codes[path[0]]
            ):
                grow([*path, n])

    for start in range(engine.CELLS):
        if codes[start] != engine.UNKNOWN:
            grow([start])
    assert len(best) >= 3
    return [[i % 8, i // 8] for i in best]


class Scenario:
    def __init__(self, name: str, description: str, seed: int, tiles: list[int], level: int):
        self.name, self.description = name, description
        self.seed, self.tiles, self.level = seed, tiles, level
        self.state = engine.new_game(seed, tiles, level)
        self.initial = self.state.to_dict()
        self.initial_digest = engine.digest(self.state)
        self.actions: list[dict[str, Any]] = []
        self.steps: list[dict[str, Any]] = []
        self.illegal: list[dict[str, Any]] = []
        self.rng = random.Random(seed)

    def do(self, action: dict[str, Any]) -> engine.ActionResult:
        result = engine.apply(self.state, action)
        self.actions.append(action)
        self.steps.append({"result": result, "digest": engine.digest(self.state)})
        return result

    def chain(self, want: str = "clear") -> engine.ActionResult:
        return self.do(pick(self.state, self.rng, want))

    def refuse(self, action: Any, code: str) -> None:
        try:
            engine.apply(self.state.copy(), action)
        except engine.ReplayError as exc:
            assert exc.code == code, (exc.code, code)
        else:
            raise AssertionError(f"{action} was accepted")
        self.illegal.append({"after": len(self.actions), "action": action, "code": code})

    def clear_level(self) -> None:
        while self.state.phase == engine.PLAYING:
            self.chain("clear")

    def data(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "seed": self.seed,
            "tiles": self.tiles,
            "level": self.level,
            "initial": {"digest": self.initial_digest, "state": self.initial},
            "actions": self.actions,
            "steps": self.steps,
            "final": {"digest": engine.digest(self.state), "state": self.state.to_dict()},
            "illegal": self.illegal,
        }


def generator_vector() -> dict[str, Any]:
    draws = []
    for seed, n in [(7, 1), (7, 2), (7, 3), (7, 80), (99, 18), (99, 256), (5, 2**21)]:
        s = engine.new_game(seed, [0], 1)
        s.rng = seed
        draws.append({"seed": seed, "n": n, "draws": [s.below(n) for _ in range(6)]})
    texts = ["", "abc", engine.state_to_json(engine.new_game(1, TILES, 3))]
    return {
        "name": "generator",
        "description": "Mulberry32 outputs, below(n), SHA-256, scoring and the level table",
        "outputs": [
            {"seed": s, "outputs": engine.generator_outputs(s, 6)}
            for s in (0, 42, 1, 123456789, 4294967295)
        ],
        "below": draws,
        "sha256": [{"text": t, "hex": hashlib.sha256(t.encode()).hexdigest()} for t in texts],
        "chain_points": [
            {"length": n, "matched": m, "points": engine.chain_points(n, m)}
            for n in (3, 4, 5, 8)
            for m in (False, True)
        ],
        "levels": [engine.level_info(n) for n in (1, 2, 3, 4, 5, 9, 10, 11, 20)],
    }


def training() -> Scenario:
    s = Scenario(
        "training", "level 1 to 2: no unknown tiles, a long chain, errors, level end", 11, TILES, 1
    )
    s.refuse({"type": "chain", "cells": [[0, 0], [1, 1]]}, "too_short")
    s.refuse({"type": "chain", "cells": [[0, 0], [1, 1], [3, 1]]}, "not_adjacent")
    s.refuse({"type": "chain", "cells": [[0, 0], [1, 1], [0, 0]]}, "repeated_cell")
    s.refuse({"type": "chain", "cells": [[7, 9], [8, 9], [8, 8]]}, "out_of_bounds")
    s.refuse({"type": "chain", "cells": [[0, 0], [1, 1], [True, 2]]}, "bad_action")
    s.refuse({"type": "chain", "cells": [[0, 0], [1, 1], [1, 2]], "t": 1}, "bad_action")
    s.refuse({"type": "swap"}, "bad_action")
    s.refuse({"type": "booster", "name": "shuffle"}, "booster_locked")
    s.refuse({"type": "booster", "name": "bomb"}, "booster_unknown")
    s.refuse({"type": "next"}, "not_cleared")
    s.chain("long")
    s.chain("mixed_attributes")
    s.do({"type": "chain", "cells": [[float(c), float(r)] for c, r in pick(s.state, s.rng, "clear")["cells"]]})  # fmt: skip
    s.clear_level()
    s.refuse(chain_action(engine.valid_chains(s.state, 1)[0]), "level_cleared")
    s.refuse({"type": "booster", "name": "reload"}, "level_cleared")
    s.do({"type": "next"})
    s.chain("clear")
    s.chain("mixed_attributes")
    return s


def matches() -> Scenario:
    s = Scenario(
        "matches", "level 3: unknown-tile matches, unknown errors, shuffle booster", 5, TILES, 3
    )
    s.chain("match")
    s.chain("too_many_unknown")
    s.chain("mixed_attributes")
    s.do({"type": "booster", "name": "shuffle"})
    s.chain("match")
    s.do({"type": "booster", "name": "shuffle"})
    s.refuse({"type": "booster", "name": "shuffle"}, "booster_used_up")
    s.refuse({"type": "booster", "name": "reload"}, "booster_locked")
    s.chain("clear")
    return s


def boosters() -> Scenario:
    for seed in range(200):
        s = Scenario(
            "boosters", "level 5: reload, remove (cost 20), shuffle, limits", seed, TILES, 5
        )
        s.refuse({"type": "booster", "name": "remove", "tile": 0}, "booster_unaffordable")
        s.do({"type": "booster", "name": "reload"})
        s.refuse({"type": "booster", "name": "reload"}, "booster_used_up")
        s.chain("clear")
        absent = [t for t in range(len(TILES)) if t not in s.state.board]
        if not absent:
            continue
        s.refuse({"type": "booster", "name": "remove", "tile": absent[0]}, "bad_tile")
        s.refuse({"type": "booster", "name": "remove", "tile": 99}, "bad_tile")
        s.refuse({"type": "booster", "name": "remove", "tile": "1"}, "bad_action")
        s.refuse({"type": "booster", "name": "remove"}, "bad_action")
        unknown = next(t for t in s.state.board if TILES[t] == engine.UNKNOWN)
        s.do({"type": "booster", "name": "remove", "tile": unknown})
        s.refuse({"type": "booster", "name": "remove", "tile": s.state.board[0]}, "booster_used_up")
        s.do({"type": "booster", "name": "shuffle"})
        s.chain("match")
        return s
    raise LookupError("no seed for the booster scenario")


def level_lost() -> Scenario:
    s = Scenario("level_lost", "level 10 (error limit 1): two errors lose the game", 3, TILES, 10)
    s.chain("clear")
    s.chain("mixed_attributes")
    s.chain("too_many_unknown")
    assert s.state.phase == engine.OVER
    s.refuse({"type": "chain", "cells": [[0, 0], [1, 1], [2, 2]]}, "game_over")
    s.refuse({"type": "booster", "name": "shuffle"}, "game_over")
    s.refuse({"type": "next"}, "game_over")
    return s


def stuck() -> Scenario:
    """200 one-tile attributes: boards rarely hold a clearing chain."""
    tiles = list(range(200))
    for seed in range(1000):
        s = Scenario("stuck", "automatic reshuffles, regeneration and repair", seed, tiles, 1)
        seen: set[str] = set()
        for _ in range(4):
            seen.update(s.chain("clear")["events"])
        if {"reshuffled", "regenerated", "repaired"} <= seen and any(
            step["result"]["events"] == ["reshuffled"] for step in s.steps
        ):
            return s
    raise LookupError("no stuck seed")


def random_play() -> Scenario:
    s = Scenario(
        "random_play", "a bot plays from level 3: clears, errors, boosters", 2024, TILES, 3
    )
    while len(s.actions) < 22:
        if s.state.phase == engine.CLEARED:
            s.do({"type": "next"})
            continue
        roll = s.rng.random()
        free = s.state.errors < engine.level_info(s.state.level)["error_limit"]
        if roll < 0.1 and free:
            s.chain("mixed_attributes")
        elif roll < 0.2 and s.state.used["shuffle"] < 2:
            s.do({"type": "booster", "name": "shuffle"})
        elif roll < 0.35:
            s.chain("long")
        else:
            try:
                s.chain("match" if roll < 0.6 else "clear")
            except LookupError:
                s.chain("clear")
    return s


def build() -> dict[str, dict[str, Any]]:
    vectors = {"generator": generator_vector()}
    for make in (training, matches, boosters, level_lost, stuck, random_play):
        sc = make()
        vectors[sc.name] = sc.data()
    return vectors


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare instead of writing")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    differ = []
    for name, data in build().items():
        text = json.dumps(data, sort_keys=True, separators=(",", ":")) + "\n"
        path = OUT / f"{name}.json"
        if args.check:
            if not path.exists() or path.read_text() != text:
                differ.append(name)
        else:
            path.write_text(text)
            print(f"{path.relative_to(ROOT)}: {len(text)} bytes")
    if differ:
        print("vectors differ from engine.py:", ", ".join(differ))
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
