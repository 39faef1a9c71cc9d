"""Properties of replay over random legal play, and engine.js agreeing with engine.py on
random games (one node process replays a batch)."""

from __future__ import annotations

import copy
import json
import random
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tilegame import engine
from tilegame.engine import ReplayError

ENGINE_JS = Path(__file__).resolve().parents[2] / "static" / "tilegame" / "engine.js"
SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
# name -> (unlock level, uses per level, cost): the docstring's table, written out again.
BOOSTER_RULES = {"shuffle": (3, 2, 0), "reload": (4, 1, 0), "remove": (5, 1, 20)}


def _walk(state: engine.GameState, rng: random.Random) -> list[list[int]]:
    """A random legal path of 3..6 cells; it may or may not clear."""
    while True:
        path = [rng.randrange(80)]
        for _ in range(rng.randint(2, 5)):
            p = path[-1]
            nxt = [
                n
                for n in range(80)
                if n not in path and max(abs(n % 8 - p % 8), abs(n // 8 - p // 8)) == 1
            ]
            if not nxt:
                break
            path.append(rng.choice(nxt))
        if len(path) >= 3:
            return [[i % 8, i // 8] for i in path]


def _extend(state: engine.GameState, cells: list[list[int]], rng: random.Random) -> None:
    """Grow a clearing chain with neighbours of its attribute while that stays clearing."""
    attr = next(state.tiles[state.board[r * 8 + c]] for c, r in cells if
                state.tiles[state.board[r * 8 + c]] != engine.UNKNOWN)  # fmt: skip
    for _ in range(rng.randint(0, 4)):
        c0, r0 = cells[-1]
        options = [
            [c, r]
            for c in range(8)
            for r in range(10)
            if [c, r] not in cells
            and max(abs(c - c0), abs(r - r0)) == 1
            and state.tiles[state.board[r * 8 + c]] == attr
        ]
        if not options:
            return
        cells.append(rng.choice(options))


def bot_action(state: engine.GameState, rng: random.Random) -> dict[str, Any]:
    """A legal action a player might make."""
    if state.phase == engine.CLEARED:
        return {"type": "next"}
    roll = rng.random()
    if roll < 0.2:
        return {"type": "chain", "cells": _walk(state, rng)}
    info = engine.level_info(state.level)
    free = [n for n, uses in info["boosters"].items() if state.used[n] < uses]
    if state.score < 20 and "remove" in free:
        free.remove("remove")
    if roll < 0.3 and free:
        name = rng.choice(free)
        action: dict[str, Any] = {"type": "booster", "name": name}
        if name == "remove":
            action["tile"] = rng.choice(state.board)
        return action
    cells = rng.choice(engine.valid_chains(state))
    if roll < 0.6:
        _extend(state, cells, rng)
    return {"type": "chain", "cells": cells}


def play(seed: int, tiles: list[int], level: int, n: int, bot_seed: int) -> dict[str, Any]:
    rng = random.Random(bot_seed)
    state = engine.new_game(seed, tiles, level)
    actions, results, digests = [], [], []
    for _ in range(n):
        if state.phase == engine.OVER:
            break
        action = bot_action(state, rng)
        results.append(engine.apply(state, action))
        actions.append(action)
        digests.append(engine.digest(state))
        check_invariants(state)
    return {"seed": seed, "tiles": tiles, "level": level, "actions": actions,
            "results": results, "digests": digests, "state": state}  # fmt: skip


def check_invariants(state: engine.GameState) -> None:
    unknown = sum(1 for t in state.board if state.tiles[t] == engine.UNKNOWN)
    assert all(0 <= t < len(state.tiles) for t in state.board)
    assert unknown <= engine.UNKNOWN_CAP
    if engine.level_info(state.level)["training"]:
        assert unknown == 0
    if state.phase == engine.PLAYING:
        assert engine.has_valid_chain(state)
        assert state.errors <= engine.level_info(state.level)["error_limit"]
    assert state.score >= 0


@st.composite
def games(draw: st.DrawFn) -> dict[str, Any]:
    n_attr = draw(st.integers(1, 6) | st.integers(20, 60))  # many: boards get stuck
    per = draw(st.integers(1, 4))
    tiles = [a for a in range(n_attr) for _ in range(per)] + [-1] * draw(st.integers(0, 3))
    return play(
        seed=draw(st.integers(0, 2**32 - 1)),
        tiles=tiles,
        level=draw(st.sampled_from([1, 2, 3, 4, 5, 6, 9, 10])),
        n=draw(st.integers(1, 18)),
        bot_seed=draw(st.integers(0, 2**16)),
    )


@SETTINGS
@given(games())
def test_any_legal_play_replays_to_the_same_digest(g):
    state, results = engine.replay(g["seed"], g["tiles"], g["actions"], g["level"])
    assert results == g["results"]
    assert engine.digest(state) == engine.digest(g["state"]) == g["digests"][-1]
    assert state.total == sum(r["points"] for r in results)
    assert state.matches == sum(1 for r in results if r["match"])
    assert state.moves == len(g["actions"])


@SETTINGS
@given(games())
def test_replaying_twice_gives_the_same_result_and_leaves_the_actions_alone(g):
    actions = copy.deepcopy(g["actions"])
    first = engine.replay(g["seed"], g["tiles"], actions, g["level"])
    second = engine.replay(g["seed"], g["tiles"], actions, g["level"])
    assert first[1] == second[1] and engine.digest(first[0]) == engine.digest(second[0])
    assert actions == g["actions"]


@SETTINGS
@given(games(), st.lists(st.integers(0, 20), max_size=3))
def test_incremental_replay_from_saved_state_equals_full_replay(g, cuts):
    actions = g["actions"]
    bounds = sorted({min(c, len(actions)) for c in cuts} | {0, len(actions)})
    state, results = None, []
    for a, b in zip(bounds, bounds[1:], strict=False):
        restored = None if state is None else engine.state_from_json(engine.state_to_json(state))
        state, part = engine.replay(g["seed"], g["tiles"], actions[a:b], g["level"], restored)
        results += part
    if state is None:
        state = engine.new_game(g["seed"], g["tiles"], g["level"])
    assert results == g["results"]
    assert engine.digest(state) == engine.digest(g["state"])


def expected_refusal(state: engine.GameState, a: Any) -> str | None:
    """The documented legality rules, written independently of the engine."""

    def integral(v: Any) -> bool:
        return type(v) is int or (type(v) is float and v.is_integer())

    if not isinstance(a, dict) or a.get("type") not in ("chain", "booster", "next"):
        return "bad_action"
    kind, name = a["type"], a.get("name")
    if kind == "chain" and (set(a) != {"type", "cells"} or not isinstance(a["cells"], list)):
        return "bad_action"
    if kind == "booster":
        if not isinstance(name, str):
            return "bad_action"
        if name not in BOOSTER_RULES:
            return "booster_unknown"
        if set(a) != ({"type", "name", "tile"} if name == "remove" else {"type", "name"}):
            return "bad_action"
        if name == "remove" and not integral(a["tile"]):
            return "bad_action"
    if kind == "next" and set(a) != {"type"}:
        return "bad_action"
    if state.phase == engine.OVER:
        return "game_over"
    if kind == "next":
        return None if state.phase == engine.CLEARED else "not_cleared"
    if state.phase == engine.CLEARED:
        return "level_cleared"
    if kind == "chain":
        cells = a["cells"]
        if not 3 <= len(cells) <= 80:
            return "too_short" if len(cells) < 3 else "too_long"
        seen: list[tuple[int, int]] = []
        for cell in cells:
            if not (isinstance(cell, list) and len(cell) == 2 and all(map(integral, cell))):
                return "bad_action"
            c, r = int(cell[0]), int(cell[1])
            if not (0 <= c < 8 and 0 <= r < 10):
                return "out_of_bounds"
            if (c, r) in seen:
                return "repeated_cell"
            if seen and max(abs(seen[-1][0] - c), abs(seen[-1][1] - r)) != 1:
                return "not_adjacent"
            seen.append((c, r))
        return None
    unlock, uses, cost = BOOSTER_RULES[name]
    if state.level < unlock:
        return "booster_locked"
    if state.used[name] >= uses:
        return "booster_used_up"
    if state.score < cost:
        return "booster_unaffordable"
    if name == "remove" and int(a["tile"]) not in state.board:
        return "bad_tile"
    return None


EXTRA_ACTIONS = [
    {"type": "next"},
    {"type": "booster", "name": "shuffle"},
    {"type": "booster", "name": "reload"},
    {"type": "booster", "name": "remove", "tile": 0},
    {"type": "booster", "name": "bomb"},
    {"type": "chain", "cells": [[0, 0], [1, 1], [2, 2]]},
    {"type": "chain", "cells": [[0, 0], [1, 1]]},
    {"type": "chain", "cells": [[3, 3], [3, 4], [3, 5]], "at": 1},
]


def mutate(actions: list[Any], rng: random.Random) -> list[Any]:
    out = copy.deepcopy(actions)
    how = rng.choice(["shift", "swap", "drop", "dup", "insert"])
    k = rng.randrange(len(out))
    if how == "shift" and out[k].get("cells"):
        cell = rng.choice(out[k]["cells"])
        cell[rng.randrange(2)] += rng.choice([-9, -2, -1, 1, 2, 9])
    elif how == "swap":
        j = rng.randrange(len(out))
        out[k], out[j] = out[j], out[k]
    elif how == "drop":
        del out[k]
    elif how == "dup":
        out.insert(k, copy.deepcopy(out[k]))
    else:
        out.insert(k, copy.deepcopy(rng.choice(EXTRA_ACTIONS)))
    return out


def check_mutated(g: dict[str, Any], mutated: list[Any]) -> None:
    state = engine.new_game(g["seed"], g["tiles"], g["level"])
    for k, action in enumerate(mutated):
        code = expected_refusal(state, action)
        if code is not None:
            with pytest.raises(ReplayError) as exc:
                engine.replay(g["seed"], g["tiles"], mutated, g["level"])
            assert (exc.value.code, exc.value.index) == (code, k)
            return
        engine.apply(state, action)
    final, _ = engine.replay(g["seed"], g["tiles"], mutated, g["level"])
    assert engine.digest(final) == engine.digest(state)


@SETTINGS
@given(games(), st.integers(0, 2**16))
def test_a_mutated_action_list_is_refused_unless_it_is_itself_legal(g, mutation_seed):
    if g["actions"]:
        check_mutated(g, mutate(g["actions"], random.Random(mutation_seed)))


NODE_REPLAY = """
import * as e from %s;
let text = "";
process.stdin.on("data", (d) => (text += d));
process.stdin.on("end", () => {
  const out = JSON.parse(text).map((g) => {
    const state = e.newGame(g.seed, g.tiles, g.level);
    const steps = [];
    try {
      for (const a of g.actions) steps.push([e.apply(state, a), e.digest(state)]);
    } catch (err) {
      return { steps, refused: err.code };
    }
    return { steps, state: e.stateToJson(state) };
  });
  process.stdout.write(JSON.stringify(out));
});
"""


def python_outcome(g: dict[str, Any]) -> dict[str, Any]:
    state = engine.new_game(g["seed"], g["tiles"], g["level"])
    steps: list[Any] = []
    try:
        for a in g["actions"]:
            steps.append([engine.apply(state, a), engine.digest(state)])
    except ReplayError as exc:
        return {"steps": steps, "refused": exc.code}
    return {"steps": steps, "state": engine.state_to_json(state)}


@pytest.mark.skipif(shutil.which("node") is None, reason="node is not installed")
def test_engine_js_agrees_with_engine_py_on_random_and_mutated_games():
    rng = random.Random(20240611)
    batch = []
    for _ in range(30):
        kinds = rng.choice([rng.randint(2, 6), rng.randint(30, 50)])
        tiles = [a for a in range(kinds) for _ in range(rng.randint(1, 5))]
        tiles += [-1] * rng.randint(0, 3)
        g = play(rng.randrange(2**32), tiles, rng.choice([1, 3, 5, 7]), 30, rng.randrange(999))
        batch.append({k: g[k] for k in ("seed", "tiles", "level", "actions")})
        batch.append({**batch[-1], "actions": mutate(g["actions"], rng)})
    script = NODE_REPLAY % json.dumps(ENGINE_JS.as_uri())
    proc = subprocess.run(
        ["node", "--input-type=module", "-e", script],
        input=json.dumps(batch),
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    js = json.loads(proc.stdout)
    py = [python_outcome(g) for g in batch]
    assert sum(len(o["steps"]) for o in py) > 500
    assert any("refused" in o for o in py) and any("state" in o for o in py[1::2])
    events = {e for o in py for step in o["steps"] for e in step[0]["events"]}
    assert {"reshuffled", "level_cleared", "level_started"} <= events, events
    for k, (a, b) in enumerate(zip(py, js, strict=True)):
        assert a == b, f"game {k} differs"
