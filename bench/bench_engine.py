"""Replay cost per action, engine.py against engine.js under node (not a test).

    python bench/bench_engine.py [--actions 2000] [--repeats 5] [--seed 7]

A bot plays one long game with engine.py (clears, long chains, matches, player errors,
boosters, level changes) on a default session's tile set (5 attributes x 5 images and 3
unknown tiles). Both engines then replay the same action list; the best of ``repeats``
runs is reported per action, with the cost of one state digest and of the server's
incremental step (restore the saved state, replay the last 20 actions). Both engines must
reach the same final digest. Needs ``node`` on PATH.
"""

from __future__ import annotations

import argparse
import json
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the repository root

from tilegame import engine  # noqa: E402

TILES = [a for a in range(5) for _ in range(5)] + [-1, -1, -1]


def long_game(n: int, seed: int) -> dict[str, Any]:
    rng = random.Random(seed)
    state = engine.new_game(seed, TILES, 1)
    actions: list[dict[str, Any]] = []
    while len(actions) < n:
        if state.phase == engine.CLEARED:
            action: dict[str, Any] = {"type": "next"}
        elif rng.random() < 0.05 and state.errors < engine.level_info(state.level)["error_limit"]:
            action = {"type": "chain", "cells": [[0, 0], [1, 0], [2, 0]]}
        elif rng.random() < 0.05 and state.level >= 3 and state.used["shuffle"] < 2:
            action = {"type": "booster", "name": "shuffle"}
        else:
            action = {"type": "chain", "cells": rng.choice(engine.valid_chains(state, 40))}
        engine.apply(state, action)
        actions.append(action)
    return {"seed": seed, "tiles": TILES, "level": 1, "actions": actions}


def best_of(repeats: int, fn: Any) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--actions", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args()

    game = long_game(args.actions, args.seed)
    acts = game["actions"]
    state, results = engine.replay(game["seed"], TILES, acts)
    kinds = {
        k: sum(1 for r in results if r["kind"] == k) for k in ("clear", "error", "booster", "next")
    }
    matches = sum(1 for r in results if r["match"])
    print(f"game: {len(acts)} actions {kinds}, {matches} matches, reached level {state.level}")

    py_replay = best_of(args.repeats, lambda: engine.replay(game["seed"], TILES, acts))
    py_action = py_replay / len(acts) * 1e6
    py_digest = (
        best_of(args.repeats, lambda: [engine.digest(state) for _ in range(200)]) / 200 * 1e6
    )
    mid, _ = engine.replay(game["seed"], TILES, acts[:-20])
    saved = engine.state_to_json(mid)
    py_incr = best_of(
        args.repeats,
        lambda: engine.replay(
            game["seed"], TILES, acts[-20:], from_state=engine.state_from_json(saved)
        ),
    )

    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as fh:
        json.dump(game, fh)
    try:
        out = subprocess.run(
            ["node", str(ROOT / "bench" / "bench_engine.mjs"), fh.name, str(args.repeats)],
            capture_output=True, text=True, check=True, timeout=600,
        ).stdout  # fmt: skip
    finally:
        Path(fh.name).unlink()
    js = json.loads(out)
    assert js["digest"] == engine.digest(state), "engine.js and engine.py disagree"

    print(f"python  replay: {py_action:8.1f} us/action   digest: {py_digest:6.1f} us")
    print(
        f"node    replay: {js['per_action_us']:8.1f} us/action   digest: {js['digest_us']:6.1f} us"
    )
    print(f"ratio python/node per action: {py_action / js['per_action_us']:.1f}x")
    print(
        f"python incremental step (restore state + 20 actions): {py_incr * 1e3:.2f} ms"
        f" vs full replay of {len(acts)}: {py_replay * 1e3:.1f} ms"
    )


if __name__ == "__main__":
    main()
