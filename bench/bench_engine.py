"""Replay cost per action, engine.py against engine.js under node (not a test).

    python bench/bench_engine.py [--actions 2000] [--passes 15] [--seed 7] [--batch 200]

A bot plays two long games with engine.py (clears, long chains, matches, player errors,
boosters, level changes): one on a default session's tile set (5 attributes x 5 images and
3 unknown tiles), one on a larger set (12 attributes x 3 images and 5 unknown tiles, where
boards run out of chains and reshuffle themselves more often). Both engines replay the
same action lists from the start, and run the server's step on every ``batch``-action
slice: restore the saved state text, replay the slice, take the digest and save the new
state (what ``tilegame.game.services`` does per submission). Both engines must reach the
same digest after every slice and at the end of every game.

Timing: ``passes`` passes alternate the engines (node runs as one process that times one
pass per request, after a JIT warm-up), and every figure is the best over the passes, so
that a busy moment of a shared machine does not fall on one side only. The clock is the
process's CPU time on both sides (``time.process_time``, ``process.cpuUsage``), which
other processes on a shared machine do not inflate; ``--clock wall`` times wall-clock
instead. Needs ``node`` on PATH.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the repository root

from tilegame import engine  # noqa: E402

SESSION = [a for a in range(5) for _ in range(5)] + [-1, -1, -1]
LARGE = [a for a in range(12) for _ in range(3)] + [-1] * 5
RATIO_GOAL = 3.0  # engine.py at most 3x engine.js per action
BATCH_GOAL_MS = 5.0  # a 200-action batch verified in under 5 ms


def long_game(n: int, seed: int, tiles: list[int]) -> dict[str, Any]:
    rng = random.Random(seed)
    state = engine.new_game(seed, tiles, 1)
    actions: list[dict[str, Any]] = []
    while len(actions) < n:
        chains = engine.valid_chains(state, 40)
        if state.phase == engine.CLEARED:
            action: dict[str, Any] = {"type": "next"}
        elif rng.random() < 0.05 and state.errors < engine.level_info(state.level)["error_limit"]:
            action = {"type": "chain", "cells": [[0, 0], [1, 0], [2, 0]]}
        elif rng.random() < 0.05 and state.level >= 3 and state.used["shuffle"] < 2:
            action = {"type": "booster", "name": "shuffle"}
        elif rng.random() < 0.02 and state.level >= 5 and not state.used["remove"]:
            if state.score >= 20:
                action = {"type": "booster", "name": "remove", "tile": rng.choice(state.board)}
            else:
                action = {"type": "chain", "cells": rng.choice(chains)}
        else:
            action = {"type": "chain", "cells": rng.choice(chains)}
        engine.apply(state, action)
        actions.append(action)
    return {"seed": seed, "tiles": tiles, "level": 1, "actions": actions}


CLOCK = {"cpu": time.process_time, "wall": time.perf_counter}
clock = CLOCK["cpu"]


def timed(fn: Callable[[], object]) -> float:
    t0 = clock()
    fn()
    return clock() - t0


def saved_states(game: dict[str, Any], batch: int) -> list[str]:
    """The state text before every ``batch``-action slice (as the server stores it)."""
    state = engine.new_game(game["seed"], game["tiles"], game["level"])
    out = []
    acts = game["actions"]
    for k in range(0, len(acts) - batch + 1, batch):
        out.append(engine.state_to_json(state))
        for a in acts[k : k + batch]:
            engine.apply(state, a)
    return out


def verify(game: dict[str, Any], saved: str, actions: list[Any]) -> tuple[str, str]:
    """The server's step: restore, replay, digest, save."""
    state, _ = engine.replay(
        game["seed"], game["tiles"], actions, from_state=engine.state_from_json(saved)
    )
    return engine.digest(state), engine.state_to_json(state)


def python_outcome(game: dict[str, Any], batch: int) -> dict[str, Any]:
    """The digests engine.js must reproduce, and the cost of one digest."""
    state, _ = engine.replay(game["seed"], game["tiles"], game["actions"], game["level"])
    digests = [
        verify(game, saved, game["actions"][k * batch : (k + 1) * batch])[0]
        for k, saved in enumerate(game["saved"])
    ]
    n = 200
    t = min(timed(lambda: [engine.digest(state) for _ in range(n)]) for _ in range(10))
    return {"digest": engine.digest(state), "batch_digests": digests, "digest_us": t / n * 1e6}


def python_pass(game: dict[str, Any], batch: int) -> dict[str, Any]:
    """One timing pass: the whole game replayed, then each slice verified once."""
    acts = game["actions"]
    replay_s = timed(lambda: engine.replay(game["seed"], game["tiles"], acts, game["level"]))
    batch_s = [
        timed(lambda s=saved, k=k: verify(game, s, acts[k * batch : (k + 1) * batch]))
        for k, saved in enumerate(game["saved"])
    ]
    return {"per_action_us": replay_s / len(acts) * 1e6, "batch_ms": [t * 1e3 for t in batch_s]}


def best(old: list[dict[str, Any]] | None, new: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per game, the lower of two passes' times."""
    if old is None:
        return new
    return [
        {
            "per_action_us": min(o["per_action_us"], n["per_action_us"]),
            "batch_ms": [min(x, y) for x, y in zip(o["batch_ms"], n["batch_ms"], strict=True)],
        }
        for o, n in zip(old, new, strict=True)
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--actions", type=int, default=2000)
    parser.add_argument("--passes", type=int, default=15)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--batch", type=int, default=200)
    parser.add_argument("--clock", choices=sorted(CLOCK), default="cpu")
    args = parser.parse_args()
    global clock
    clock = CLOCK[args.clock]

    games = [
        long_game(args.actions, args.seed, SESSION),
        long_game(args.actions, args.seed + 1, LARGE),
    ]
    for game in games:
        game["saved"] = saved_states(game, args.batch)
        state, results = engine.replay(game["seed"], game["tiles"], game["actions"])
        kinds = {
            k: sum(1 for r in results if r["kind"] == k)
            for k in ("clear", "error", "booster", "next")
        }
        events = [e for r in results for e in r["events"]]
        print(
            f"game on {len(game['tiles'])} tiles: {len(game['actions'])} actions {kinds}, "
            f"{sum(1 for r in results if r['match'])} matches, "
            f"{events.count('reshuffled')} automatic reshuffles, reached level {state.level}"
        )

    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as fh:
        json.dump({"batch": args.batch, "games": games}, fh)
    node = subprocess.Popen(
        ["node", str(ROOT / "bench" / "bench_engine.mjs"), fh.name, args.clock],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert node.stdin is not None and node.stdout is not None
    try:
        js_outcome = json.loads(node.stdout.readline())  # after its warm-up
        py_outcome = [python_outcome(g, args.batch) for g in games]
        for p, j in zip(py_outcome, js_outcome, strict=True):
            assert p["digest"] == j["digest"], "engine.js and engine.py disagree (final state)"
            assert p["batch_digests"] == j["batch_digests"], "engine.js and engine.py disagree"
        checked = sum(len(p["batch_digests"]) for p in py_outcome)
        print(f"digests equal in both engines: {len(games)} final states, {checked} batch states")
        print(f"timing: best of {args.passes} alternating passes, {args.clock} time")
        py = js = None
        for _ in range(args.passes):
            py = best(py, [python_pass(g, args.batch) for g in games])
            node.stdin.write("pass\n")
            node.stdin.flush()
            js = best(js, json.loads(node.stdout.readline()))
        node.stdin.close()
        node.wait(timeout=60)
    finally:
        node.kill()
        Path(fh.name).unlink()
    assert py is not None and js is not None

    for game, p, j in zip(games, py, js, strict=True):
        print(
            f"  {len(game['tiles'])} tiles: python {p['per_action_us']:6.2f} us/action, "
            f"node {j['per_action_us']:6.2f} us/action, "
            f"ratio {p['per_action_us'] / j['per_action_us']:.2f}x"
        )
    total = sum(len(g["actions"]) for g in games)
    py_us = sum(p["per_action_us"] * len(g["actions"]) for g, p in zip(games, py, strict=True))
    js_us = sum(j["per_action_us"] * len(g["actions"]) for g, j in zip(games, js, strict=True))
    py_us, js_us = py_us / total, js_us / total
    ratio = py_us / js_us
    print(f"python  replay: {py_us:6.2f} us/action   digest: {py_outcome[0]['digest_us']:6.1f} us")
    print(f"node    replay: {js_us:6.2f} us/action   digest: {js_outcome[0]['digest_us']:6.1f} us")
    print(
        f"ratio python/node per action: {ratio:.2f}x "
        f"(goal <= {RATIO_GOAL:g}x: {'met' if ratio <= RATIO_GOAL else 'NOT met'})"
    )
    py_ms = [t for p in py for t in p["batch_ms"]]
    js_ms = [t for j in js for t in j["batch_ms"]]
    worst = max(py_ms)
    print(
        f"{args.batch}-action batch verified (restore + replay + digest + save), "
        f"{len(py_ms)} batches: python median {statistics.median(py_ms):.2f} ms, "
        f"worst {worst:.2f} ms; node median {statistics.median(js_ms):.2f} ms, "
        f"worst {max(js_ms):.2f} ms "
        f"(goal < {BATCH_GOAL_MS:g} ms: {'met' if worst < BATCH_GOAL_MS else 'NOT met'})"
    )


if __name__ == "__main__":
    main()
