"""engine.py's flat hot paths against slow references written from its docstring: the refill
after a clear or a remove (gravity, column order, the unknown cap), the list of clearing
chains, the canonical state text, and the input shapes that leave the fast paths."""

from __future__ import annotations

import json
import random
from typing import Any

import pytest

from tilegame import engine
from tilegame.engine_state import canonical_json

SESSION = [a for a in range(5) for _ in range(5)] + [-1, -1, -1]
BOARD_CHANGES = {"reshuffled", "regenerated", "repaired"}


class Draws:
    """The game's generator, one ``mulberry32`` step at a time."""

    def __init__(self, rng: int) -> None:
        self.rng = rng

    def below(self, n: int) -> int:
        self.rng, u = engine.mulberry32(self.rng)
        return (u * n) >> 32


def reference_refill(
    tiles: list[int], level: int, board: list[int], cleared: list[int], rng: int
) -> tuple[list[int], int]:
    """The board and generator state after clearing ``cleared``: tiles fall keeping their
    order, then the holes are filled column by column (left to right), each top to bottom;
    a drawn unknown tile while the board holds ``UNKNOWN_CAP`` unknown cells is replaced by
    one more draw among the known tiles; training levels draw known tiles only."""
    known = [i for i, code in enumerate(tiles) if code != engine.UNKNOWN]
    gen = Draws(rng)
    columns: list[list[int | None]] = [[board[r * 8 + c] for r in range(10)] for c in range(8)]
    for i in cleared:
        columns[i % 8][i // 8] = None
    for c, column in enumerate(columns):
        kept = [t for t in column if t is not None]
        columns[c] = [None] * (10 - len(kept)) + kept
    unknown = sum(1 for col in columns for t in col if t is not None and tiles[t] == -1)
    for column in columns:
        for r, t in enumerate(column):
            if t is not None:
                continue
            if level <= 2:
                t = known[gen.below(len(known))]
            else:
                t = gen.below(len(tiles))
                if tiles[t] == engine.UNKNOWN and unknown >= engine.UNKNOWN_CAP:
                    t = known[gen.below(len(known))]
            column[r] = t
            unknown += tiles[t] == engine.UNKNOWN
    return [int(columns[c][r] or 0) for r in range(10) for c in range(8)], gen.rng


def random_board(rng: random.Random, tiles: list[int]) -> list[int]:
    """A board with 0..7 unknown cells (around the cap) and known tiles elsewhere."""
    known = [i for i, code in enumerate(tiles) if code != engine.UNKNOWN]
    unknown = [i for i, code in enumerate(tiles) if code == engine.UNKNOWN]
    board = [rng.choice(known) for _ in range(80)]
    for i in rng.sample(range(80), rng.randint(0, 7)):
        board[i] = rng.choice(unknown)
    return board


def longer(state: engine.GameState, cells: list[list[int]], rng: random.Random) -> None:
    """Extend a clearing chain by neighbours holding its attribute (it keeps clearing)."""
    codes = [state.tiles[t] for t in state.board]
    attr = next(codes[r * 8 + c] for c, r in cells if codes[r * 8 + c] != engine.UNKNOWN)
    for _ in range(rng.randint(0, 6)):
        c, r = cells[-1]
        free = [
            [c + dc, r + dr]
            for dc in (-1, 0, 1)
            for dr in (-1, 0, 1)
            if 0 <= c + dc < 8 and 0 <= r + dr < 10 and [c + dc, r + dr] not in cells
            and codes[(r + dr) * 8 + c + dc] == attr
        ]  # fmt: skip
        if not free:
            return
        cells.append(rng.choice(free))


TILE_SETS = [SESSION, [0, 0, 1, 1, 2, -1, -1, -1], [0, 1, -1], [*range(12), -1]]


@pytest.mark.parametrize("tiles", TILE_SETS)
def test_a_clear_refills_as_the_written_rule_says(tiles):
    rng = random.Random(len(tiles))
    compared = capped = 0
    for k in range(150):
        level = rng.choice([1, 2, 3, 4, 7, 12])
        state = engine.new_game(rng.randrange(2**32), tiles, level)
        state.board = random_board(rng, tiles)
        chains = engine.valid_chains(state)
        if not chains:
            continue
        cells = rng.choice(chains)
        longer(state, cells, rng)
        index = [r * 8 + c for c, r in cells]
        expected = reference_refill(tiles, level, state.board, index, state.rng)
        before = sum(1 for t in state.board if tiles[t] == -1)
        result = engine.apply(state, {"type": "chain", "cells": cells})
        assert result["ok"] and result["cells"] == cells, k
        if BOARD_CHANGES.isdisjoint(result["events"]):
            assert (state.board, state.rng) == expected, k
            compared += 1
            capped += level > 2 and before >= engine.UNKNOWN_CAP
    assert compared > 100
    if -1 in tiles:
        assert capped > 5  # the cap was in force for some refills


def test_a_remove_refills_as_the_written_rule_says():
    rng = random.Random(5)
    compared = unknown_removed = many = 0
    for tiles in TILE_SETS:
        for _ in range(60):
            state = engine.new_game(rng.randrange(2**32), tiles, 5)
            state.board = random_board(rng, tiles)
            state.score = 20
            tile = rng.choice(state.board)
            index = [i for i, t in enumerate(state.board) if t == tile]
            expected = reference_refill(tiles, 5, state.board, index, state.rng)
            result = engine.apply(state, {"type": "booster", "name": "remove", "tile": tile})
            assert result["cells"] == [[i % 8, i // 8] for i in index]
            if BOARD_CHANGES.isdisjoint(result["events"]):
                assert (state.board, state.rng) == expected
                compared += 1
                unknown_removed += tiles[tile] == engine.UNKNOWN
                many += len(index) >= 32  # a refill as long as a new board's
    assert compared > 150 and unknown_removed > 5 and many > 5


def reference_valid_chains(state: engine.GameState) -> list[list[list[int]]]:
    """Every path a-m-b (a < b, both 8-neighbours of m) whose known tiles share one attribute,
    with at least one known and at most one unknown, ordered by m, a, b."""
    codes = [state.tiles[t] for t in state.board]
    out = []
    for m in range(80):
        near = [
            n for n in range(80) if n != m and max(abs(n % 8 - m % 8), abs(n // 8 - m // 8)) == 1
        ]
        for a in near:
            for b in near:
                trio = [codes[a], codes[m], codes[b]]
                known = {x for x in trio if x != engine.UNKNOWN}
                if a < b and len(known) == 1 and trio.count(engine.UNKNOWN) <= 1:
                    out.append([[i % 8, i // 8] for i in (a, m, b)])
    return out


def test_valid_chains_are_every_clearing_three_cell_path():
    rng = random.Random(2)
    for tiles in TILE_SETS:
        state = engine.new_game(1, tiles, 3)
        for _ in range(40):
            state.board = random_board(rng, tiles)
            want = reference_valid_chains(state)
            assert engine.valid_chains(state) == want
            assert engine.has_valid_chain(state) == bool(want)
            assert engine.valid_chains(state, 3) == want[:3]


def played(seed: int, count: int) -> tuple[engine.GameState, list[dict[str, Any]]]:
    rng = random.Random(seed)
    state = engine.new_game(seed, SESSION, 3)
    actions: list[dict[str, Any]] = []
    for _ in range(count):
        if state.phase == engine.CLEARED:
            action: dict[str, Any] = {"type": "next"}
        elif state.used["shuffle"] < 2 and rng.random() < 0.1:
            action = {"type": "booster", "name": "shuffle"}
        else:
            action = {"type": "chain", "cells": rng.choice(engine.valid_chains(state))}
        engine.apply(state, action)
        actions.append(action)
    return state, actions


def test_the_state_text_is_the_general_canonical_encoding():
    for seed in range(5):
        state, _ = played(seed, 40)
        text = engine.state_to_json(state)
        assert text == canonical_json(state.to_dict())
        assert engine.state_from_json(text) == state
    odd = engine.new_game(3, SESSION, 3)
    odd.board[5] = 2.0  # type: ignore[call-overload]  # not the engine's, but printed as is
    assert engine.state_to_json(odd) == canonical_json(odd.to_dict())
    assert '"board":[' + ",".join(map(str, odd.board)) in engine.state_to_json(odd)


def test_a_state_text_with_integral_floats_restores_as_integers():
    state, _ = played(1, 20)
    d = state.to_dict()
    d["board"] = [float(t) for t in d["board"]]
    d["score"] = float(d["score"])
    back = engine.state_from_json(json.dumps(d))
    assert back == state and all(type(t) is int for t in back.board)
    assert engine.digest(back) == engine.digest(state)


def test_tuples_and_integral_floats_in_cells_replay_like_lists_of_ints():
    state, actions = played(4, 60)
    as_tuples = [
        {**a, "cells": tuple(tuple(cell) for cell in a["cells"])} if "cells" in a else a
        for a in actions
    ]
    as_floats = [
        {**a, "cells": [[float(c), float(r)] for c, r in a["cells"]]} if "cells" in a else a
        for a in actions
    ]
    for variant in (as_tuples, as_floats):
        final, _ = engine.replay(4, SESSION, variant, 3)
        assert engine.digest(final) == engine.digest(state)


def test_states_of_different_tile_sets_can_be_played_in_turns():
    sets = [SESSION, [0, 1, 2, -1], [*range(40), -1, -1]]
    games = []
    for k, tiles in enumerate(sets):
        rng = random.Random(k)
        state = engine.new_game(k, tiles, 3)
        acts = []
        for _ in range(25):
            if state.phase == engine.CLEARED:
                acts.append({"type": "next"})
            else:
                acts.append({"type": "chain", "cells": rng.choice(engine.valid_chains(state))})
            engine.apply(state, acts[-1])
        games.append((tiles, acts, engine.digest(state)))
    states = [engine.new_game(k, tiles, 3) for k, (tiles, _, _) in enumerate(games)]
    for step in range(25):
        for state, (_, acts, _) in zip(states, games, strict=True):
            engine.apply(state, acts[step])
    assert [engine.digest(s) for s in states] == [d for _, _, d in games]


@pytest.mark.parametrize(
    "tiles",
    [
        [*range(40), -1, -1],  # many attributes: boards without a chain are common
        [a for a in range(40) for _ in range(2)] + [-1] * 6,  # two images per attribute
        [*range(255), -1],  # more attributes than the whole-board test ranks in a byte
    ],
)
def test_boards_with_and_without_a_chain_are_told_apart(tiles):
    rng = random.Random(len(tiles))
    state = engine.new_game(1, tiles, 3)
    seen = set()
    for _ in range(60):
        state.board = random_board(rng, tiles)
        if rng.random() < 0.5:  # unknown cells with two equal neighbours, or not
            for i in rng.sample(range(80), 3):
                state.board[i] = len(tiles) - 1
        want = bool(reference_valid_chains(state))
        assert engine.has_valid_chain(state) == want
        seen.add(want)
    assert seen == {True, False}
