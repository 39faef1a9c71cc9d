"""The game's rules as a player sees them, and the shared vectors replayed with engine.py."""

from __future__ import annotations

import hashlib
import json
import random
from collections import Counter
from pathlib import Path
from typing import Any

import pytest

from tilegame import engine
from tilegame.engine import ReplayError

VECTORS = sorted((Path(__file__).resolve().parents[1] / "vectors").glob("*.json"))
SCENARIOS = [json.loads(p.read_text()) for p in VECTORS if p.stem != "generator"]
GENERATOR = json.loads((VECTORS[0].parent / "generator.json").read_text())
# Five attributes with five images each, two requests and a honeypot.
SESSION = [a for a in range(5) for _ in range(5)] + [-1, -1, -1]


def chain(*cells: tuple[int, int]) -> dict[str, Any]:
    return {"type": "chain", "cells": [list(c) for c in cells]}


def at(c: int, r: int) -> int:
    return r * engine.COLS + c


def draws(state: engine.GameState, n: int, count: int) -> list[int]:
    """The next ``count`` indices below ``n`` the game's generator will produce."""
    return [(u * n) >> 32 for u in engine.generator_outputs(state.rng, count)]


def staged(tiles: list[int], level: int, board: list[int]) -> engine.GameState:
    state = engine.new_game(9, tiles, level)
    state.board = list(board)
    return state


def code(state: engine.GameState, c: int, r: int) -> int:
    return state.tiles[state.board[at(c, r)]]


# --- generator ---------------------------------------------------------------------------


def test_mulberry32_gives_the_published_outputs():
    assert engine.generator_outputs(0, 3) == [1144304738, 1416247, 958946056]
    assert engine.generator_outputs(42, 3) == [2581720956, 1925393290, 3661312704]


def test_below_is_the_high_part_of_u_times_n():
    state = engine.new_game(5, [0], 1)
    state.rng = 5
    expected = [(u * 80) >> 32 for u in engine.generator_outputs(5, 50)]
    got = [state.below(80) for _ in range(50)]
    assert got == expected
    assert all(0 <= g < 80 for g in got) and len(set(got)) > 20


def test_bad_seed_level_or_tile_set_is_refused():
    for seed in (-1, 2**32, 1.5, True, "7"):
        with pytest.raises(ReplayError) as exc:
            engine.new_game(seed, SESSION)  # type: ignore[arg-type]
        assert exc.value.code == "bad_seed"
    for level in (0, 10_000, 2.5):
        with pytest.raises(ReplayError, match="bad_level"):
            engine.new_game(1, SESSION, level)  # type: ignore[arg-type]
    for tiles in ([], [-1, -1], [0, -2], [0, 70_000], [0] * 257, [0, "a"]):
        with pytest.raises(ReplayError, match="bad_tileset"):
            engine.new_game(1, tiles)


# --- board fill, gravity and refill ------------------------------------------------------


def test_a_new_board_is_filled_row_major_from_the_generator():
    tiles = [0, 0, 1, 1]
    state = engine.new_game(77, tiles, 1)
    assert state.reshuffles == 0
    assert state.board == [(u * 4) >> 32 for u in engine.generator_outputs(77, 80)]


def _seeded(seed: int) -> engine.GameState:
    """A game whose generator is back at ``seed``."""
    state = engine.new_game(seed, [0], 1)
    state.rng = seed
    return state


def test_training_levels_never_show_unknown_tiles():
    for seed in range(20):
        for level in (1, 2):
            state = engine.new_game(seed, SESSION, level)
            assert all(t < 25 for t in state.board)
    later = [engine.new_game(seed, SESSION, 3) for seed in range(20)]
    assert any(t >= 25 for s in later for t in s.board)


def test_unknown_tiles_are_capped_and_replaced_by_one_more_draw():
    tiles = [0] + [-1] * 7
    state = engine.new_game(3, tiles, 3)
    assert state.reshuffles == 0
    expected, unknown, outputs = [], 0, iter(engine.generator_outputs(3, 200))
    for _ in range(80):
        t = (next(outputs) * 8) >> 32
        if t > 0 and unknown >= engine.UNKNOWN_CAP:
            next(outputs)  # one more draw among the known tiles: there is only tile 0
            t = 0
        unknown += t > 0
        expected.append(t)
    assert state.board == expected
    assert sum(1 for t in state.board if t > 0) == engine.UNKNOWN_CAP


def _column_board() -> list[int]:
    # tiles 0..2 share attribute 0; tiles 3..12 are distinct attributes 1..10.
    board = [3 + (c + r) % 10 for r in range(10) for c in range(8)]
    for r in range(7):
        board[at(0, r)] = 3 + r  # column 0 top to bottom: tiles 3..9
    board[at(0, 8)], board[at(0, 9)], board[at(1, 9)] = 0, 1, 2
    board[at(7, 7)], board[at(7, 8)], board[at(7, 9)] = 0, 1, 2  # keeps a chain on the board
    return board


TILES_13 = [0, 0, 0, *range(1, 11)]


def test_cleared_tiles_fall_in_order_and_refill_column_by_column_top_to_bottom():
    state = staged(TILES_13, 1, _column_board())
    above0 = [state.board[at(0, r)] for r in range(8)]
    above1 = [state.board[at(1, r)] for r in range(9)]
    new = draws(state, 13, 3)
    result = engine.apply(state, chain((0, 8), (0, 9), (1, 9)))
    assert result["ok"] and result["cells"] == [[0, 8], [0, 9], [1, 9]]
    assert [state.board[at(0, r)] for r in range(10)] == [new[0], new[1], *above0]
    assert [state.board[at(1, r)] for r in range(10)] == [new[2], *above1]
    assert state.board[at(7, 9)] == 2  # untouched columns stay put


def test_diagonal_chains_are_adjacent_and_knight_moves_are_not():
    state = staged(TILES_13, 1, _column_board())
    with pytest.raises(ReplayError, match="not_adjacent"):
        engine.apply(state, chain((0, 9), (1, 9), (3, 8)))
    state.board[at(1, 8)] = 0
    assert engine.apply(state, chain((0, 9), (1, 8), (1, 9)))["ok"]


@pytest.mark.parametrize(
    ("cells", "code"),
    [
        ([[0, 0], [1, 1]], "too_short"),
        ([[0, 0], [1, 1], [0, 0]], "repeated_cell"),
        ([[0, 0], [1, 1], [1, 1]], "repeated_cell"),
        ([[6, 9], [7, 9], [8, 9]], "out_of_bounds"),
        ([[0, -1], [0, 0], [0, 1]], "out_of_bounds"),
        ([[0, 0], [2, 0], [1, 0]], "not_adjacent"),
        ([[0, 0], [1, 0], [1, 0.5]], "bad_action"),
        ([[0, 0], [1, 0], [False, 0]], "bad_action"),
        ([[0, 0], [1, 0], [2]], "bad_action"),
        ([[c, 0] for c in range(8)] * 11, "too_long"),
    ],
)
def test_impossible_chains_are_refused_and_change_nothing(cells, code):
    state = engine.new_game(4, SESSION, 3)
    before = engine.state_to_json(state)
    with pytest.raises(ReplayError) as exc:
        engine.apply(state, {"type": "chain", "cells": cells})
    assert exc.value.code == code
    assert engine.state_to_json(state) == before


def test_malformed_actions_are_refused():
    state = engine.new_game(4, SESSION, 5)
    for action in (
        None,
        [],
        {"type": "chain"},
        {"type": "chain", "cells": "0,0"},
        {"type": "chain", "cells": [[0, 0], [1, 0], [2, 0]], "extra": 1},
        {"type": "next", "level": 2},
        {"type": "booster"},
        {"type": "booster", "name": "shuffle", "tile": 1},
        {"type": "booster", "name": "remove", "tile": None},
    ):
        with pytest.raises(ReplayError) as exc:
            engine.apply(state, action)
        assert exc.value.code == "bad_action", action
    with pytest.raises(ReplayError, match="booster_unknown"):
        engine.apply(state, {"type": "booster", "name": "bomb"})


# --- what clears ---------------------------------------------------------------------------

TILES_MIX = [0, 0, 1, -1, -1]  # tiles 0, 1: attribute 0; tile 2: attribute 1; 3, 4 unknown


def _mix_state(row9: list[int]) -> engine.GameState:
    board = [2 if (c + r) % 2 else 0 for r in range(10) for c in range(8)]
    board[at(0, 0)] = board[at(1, 0)] = board[at(2, 0)] = 0  # a spare chain
    board[at(3, 9)], board[at(4, 9)], board[at(5, 9)], board[at(6, 9)] = row9
    return staged(TILES_MIX, 3, board)


ROW = chain((3, 9), (4, 9), (5, 9))


def test_different_images_of_one_attribute_clear():
    state = _mix_state([0, 1, 0, 2])
    r = engine.apply(state, ROW)
    assert (r["ok"], r["kind"], r["match"], r["points"]) == (True, "clear", None, 30)
    assert state.score == state.total == 30


def test_one_unknown_tile_clears_and_yields_a_match_to_the_chain_attribute():
    state = _mix_state([0, 3, 1, 2])
    r = engine.apply(state, ROW)
    assert r["ok"] and r["match"] == {"tile": 3, "attribute": 0, "cell": [4, 9]}
    assert r["points"] == 30 + engine.MATCH_BONUS and state.matches == 1
    state = _mix_state([2, 2, 4, 0])
    assert engine.apply(state, ROW)["match"] == {"tile": 4, "attribute": 1, "cell": [5, 9]}


@pytest.mark.parametrize(
    ("row9", "reason"),
    [
        ([0, 2, 0, 0], "mixed_attributes"),
        ([3, 0, 4, 0], "too_many_unknown"),
        ([3, 3, 0, 0], "too_many_unknown"),  # the same unknown image twice
        ([3, 4, 3, 0], "no_known"),
        ([3, 4, 2, 0], "too_many_unknown"),
    ],
)
def test_a_wrong_chain_is_a_player_error_that_changes_only_the_error_count(row9, reason):
    state = _mix_state(row9)
    before = state.copy()
    r = engine.apply(state, ROW)
    assert (r["ok"], r["kind"], r["reason"], r["cells"], r["match"]) == (
        False,
        "error",
        reason,
        [],
        None,
    )
    assert state.errors == 1 and state.moves == 1
    state.errors, state.moves = 0, 0
    assert state == before


def test_long_chains_score_a_bonus():
    assert [engine.chain_points(n, False) for n in (3, 4, 5, 6, 8)] == [30, 45, 70, 105, 205]
    state = _mix_state([0, 1, 0, 1])
    r = engine.apply(state, chain((3, 9), (4, 9), (5, 9), (6, 9)))
    assert r["points"] == 45 and state.score == 45


# --- staying playable ----------------------------------------------------------------------

MANY = list(range(200))  # 200 one-image attributes: boards are rarely playable


def test_a_board_without_a_clearing_chain_reshuffles_itself():
    games = [engine.new_game(seed, MANY, 1) for seed in range(30)]
    assert all(engine.has_valid_chain(g) for g in games)
    assert any(g.reshuffles > 0 for g in games)
    assert all(engine.valid_chains(g) for g in games)


def test_when_reshuffles_fail_the_board_is_regenerated_then_repaired():
    for seed in range(100):
        state = engine.new_game(seed, MANY, 1)
        r = engine.apply(state, {"type": "chain", "cells": engine.valid_chains(state, 1)[0]})
        if "repaired" in r["events"]:
            break
    else:
        pytest.fail("no seed needed a repair")
    assert r["events"] == ["reshuffled"] * 8 + ["regenerated"] * 2 + ["repaired"]
    assert [state.board[at(c, 9)] for c in range(3)] == [0, 0, 0]
    assert engine.has_valid_chain(state)


def test_a_board_is_playable_exactly_when_some_three_cell_chain_clears():
    rng = random.Random(0)
    tiles = [*range(30), -1, -1]
    state = engine.new_game(1, tiles, 3)
    seen = Counter()
    for _ in range(400):
        state.board = [rng.randrange(len(tiles)) for _ in range(80)]
        found = engine.valid_chains(state)
        assert engine.has_valid_chain(state) == bool(found)
        only_unknown = bool(found) and all(
            any(code(state, c, r) == engine.UNKNOWN for c, r in cells) for cells in found
        )
        seen[("none" if not found else "via unknown only" if only_unknown else "known")] += 1
    assert len(seen) == 3, seen


def test_valid_chains_lists_exactly_the_clearing_three_cell_chains():
    state = _mix_state([0, 3, 1, 2])
    found = engine.valid_chains(state)
    assert [[3, 9], [4, 9], [5, 9]] in found and [[0, 0], [1, 0], [2, 0]] in found
    for cells in found:
        assert engine.apply(state.copy(), {"type": "chain", "cells": cells})["ok"]
    assert engine.valid_chains(state, 2) == found[:2]


# --- levels --------------------------------------------------------------------------------


def test_higher_levels_ask_more_and_forgive_less():
    infos = [engine.level_info(n) for n in range(1, 30)]
    assert [i["training"] for i in infos[:4]] == [True, True, False, False]
    assert all(a["target"] < b["target"] for a, b in zip(infos, infos[1:], strict=False))
    assert all(a["error_limit"] >= b["error_limit"] for a, b in zip(infos, infos[1:], strict=False))
    assert infos[0]["error_limit"] > infos[-1]["error_limit"] >= 1


def _play_until(state: engine.GameState, phase: int) -> None:
    while state.phase != phase:
        engine.apply(state, {"type": "chain", "cells": engine.valid_chains(state, 1)[0]})


def test_reaching_the_target_clears_the_level_and_next_starts_the_following_one():
    state = engine.new_game(12, SESSION, 1)
    _play_until(state, engine.CLEARED)
    assert state.score >= 200 and state.level == 1
    with pytest.raises(ReplayError, match="level_cleared"):
        engine.apply(state, {"type": "chain", "cells": [[0, 0], [1, 0], [2, 0]]})
    total, board = state.total, list(state.board)
    r = engine.apply(state, {"type": "next"})
    assert r["events"][0] == "level_started"
    assert (state.level, state.score, state.errors, state.total) == (2, 0, 0, total)
    assert state.board != board and state.phase == engine.PLAYING
    with pytest.raises(ReplayError, match="not_cleared"):
        engine.apply(state, {"type": "next"})


def test_reaching_the_target_exactly_clears_the_level():
    state = engine.new_game(3, [0, 0, 1, 1], 1)
    state.score = engine.level_info(1)["target"] - 30
    r = engine.apply(state, {"type": "chain", "cells": engine.valid_chains(state, 1)[0]})
    assert r["points"] == 30 and r["events"] == ["level_cleared"]
    assert state.phase == engine.CLEARED


def test_one_error_more_than_the_limit_ends_the_game():
    state = _mix_state([0, 2, 0, 0])
    state.level = 9  # error limit 2
    for n in (1, 2):
        r = engine.apply(state, ROW)
        assert state.errors == n and state.phase == engine.PLAYING and r["events"] == []
    assert engine.apply(state, ROW)["events"] == ["level_lost"]
    assert state.phase == engine.OVER
    for action in (ROW, {"type": "next"}, {"type": "booster", "name": "shuffle"}):
        with pytest.raises(ReplayError, match="game_over"):
            engine.apply(state, action)


# --- boosters ------------------------------------------------------------------------------


@pytest.mark.parametrize(("name", "unlock"), [("shuffle", 3), ("reload", 4), ("remove", 5)])
def test_boosters_unlock_by_level(name, unlock):
    action: dict[str, Any] = {"type": "booster", "name": name}
    for level in (unlock - 1, unlock):
        state = engine.new_game(6, SESSION, level)
        state.score = 100
        if name == "remove":
            action["tile"] = state.board[0]
        if level < unlock:
            with pytest.raises(ReplayError, match="booster_locked"):
                engine.apply(state, action)
            assert name not in engine.level_info(level)["boosters"]
        else:
            assert engine.apply(state, action)["kind"] == "booster"


def test_shuffle_moves_the_same_tiles_and_has_two_uses_per_level():
    state = engine.new_game(21, SESSION, 3)
    before = list(state.board)
    engine.apply(state, {"type": "booster", "name": "shuffle"})
    assert state.board != before and Counter(state.board) == Counter(before)
    engine.apply(state, {"type": "booster", "name": "shuffle"})
    with pytest.raises(ReplayError, match="booster_used_up"):
        engine.apply(state, {"type": "booster", "name": "shuffle"})
    _play_until(state, engine.CLEARED)
    engine.apply(state, {"type": "next"})
    assert engine.apply(state, {"type": "booster", "name": "shuffle"})["ok"]


def test_reload_deals_a_new_board_once_per_level():
    state = engine.new_game(21, SESSION, 4)
    before = list(state.board)
    r = engine.apply(state, {"type": "booster", "name": "reload"})
    assert r["points"] == 0 and state.board != before
    with pytest.raises(ReplayError, match="booster_used_up"):
        engine.apply(state, {"type": "booster", "name": "reload"})


def test_remove_clears_every_tile_of_one_kind_for_20_points():
    state = engine.new_game(21, SESSION, 5)
    with pytest.raises(ReplayError, match="booster_unaffordable"):
        engine.apply(state, {"type": "booster", "name": "remove", "tile": state.board[0]})
    state.score = 25
    tile = state.board[0]
    where = [[i % 8, i // 8] for i, t in enumerate(state.board) if t == tile]
    missing = next(t for t in range(len(SESSION)) if t not in state.board)
    with pytest.raises(ReplayError, match="bad_tile"):
        engine.apply(state, {"type": "booster", "name": "remove", "tile": missing})
    r = engine.apply(state, {"type": "booster", "name": "remove", "tile": tile})
    assert r["cells"] == where and r["points"] == -20 and r["match"] is None
    assert state.score == 5 and state.matches == 0
    state = engine.new_game(21, SESSION, 5)
    state.score = 20
    assert engine.apply(state, {"type": "booster", "name": "remove", "tile": 0})["points"] == -20


# --- state, digest and replay --------------------------------------------------------------


def test_state_json_is_canonical_and_round_trips():
    state = engine.new_game(8, SESSION, 3)
    engine.apply(state, {"type": "chain", "cells": engine.valid_chains(state, 1)[0]})
    text = engine.state_to_json(state)
    assert " " not in text and list(json.loads(text)) == sorted(json.loads(text))
    assert engine.digest(state) == hashlib.sha256(text.encode()).hexdigest()
    back = engine.state_from_json(text)
    assert back == state and engine.state_to_json(back) == text


@pytest.mark.parametrize(
    "damage",
    [
        lambda d: d.pop("rng"),
        lambda d: d.update(v=2),
        lambda d: d.update(errors=-1),
        lambda d: d.update(rng=2**32),
        lambda d: d.update(board=d["board"][:79]),
        lambda d: d.update(board=[99] * 80),
        lambda d: d.update(used={"shuffle": 0}),
        lambda d: d.update(phase=3),
        lambda d: d.update(level=True),
    ],
)
def test_a_damaged_state_is_refused(damage):
    d = engine.new_game(8, SESSION, 3).to_dict()
    damage(d)
    with pytest.raises(ReplayError, match="bad_state"):
        engine.state_from_json(json.dumps(d))


def test_replay_reports_the_index_of_the_first_illegal_action_and_keeps_its_input():
    state = engine.new_game(8, SESSION, 3)
    good = {"type": "chain", "cells": engine.valid_chains(state, 1)[0]}
    start = state.copy()
    with pytest.raises(ReplayError) as exc:
        engine.replay(8, SESSION, [good, chain((0, 0), (5, 5), (0, 1))], from_state=start)
    assert (exc.value.code, exc.value.index) == ("not_adjacent", 1)
    assert start == state
    with pytest.raises(ReplayError, match="state_mismatch"):
        engine.replay(9, SESSION, [good], from_state=start)


def test_encode_tiles_numbers_attributes_by_first_appearance():
    tiles = [{"attribute": "soft"}, {"token": "x1"}, {"attribute": "hard"}, {"attribute": "soft"}]
    assert engine.encode_tiles(tiles) == ([0, -1, 1, 0], ["soft", "hard"])


# --- shared vectors ------------------------------------------------------------------------


def test_generator_vector_matches_engine():
    for row in GENERATOR["outputs"]:
        assert engine.generator_outputs(row["seed"], len(row["outputs"])) == row["outputs"]
    for row in GENERATOR["below"]:
        s = _seeded(row["seed"])
        assert [s.below(row["n"]) for _ in row["draws"]] == row["draws"]
    for row in GENERATOR["levels"]:
        assert engine.level_info(row["level"]) == row


@pytest.mark.parametrize("v", SCENARIOS, ids=[v["name"] for v in SCENARIOS])
def test_vectors_replay_step_by_step(v):
    state = engine.new_game(v["seed"], v["tiles"], v["level"])
    assert state.to_dict() == v["initial"]["state"]
    assert engine.digest(state) == v["initial"]["digest"]
    for k, action in enumerate(v["actions"]):
        assert engine.apply(state, action) == v["steps"][k]["result"], k
        assert engine.digest(state) == v["steps"][k]["digest"], k
    assert state.to_dict() == v["final"]["state"]
    half = len(v["actions"]) // 2
    mid, _ = engine.replay(v["seed"], v["tiles"], v["actions"][:half], v["level"])
    resumed = engine.state_from_json(engine.state_to_json(mid))
    end, _ = engine.replay(v["seed"], v["tiles"], v["actions"][half:], from_state=resumed)
    assert engine.digest(end) == v["final"]["digest"]


@pytest.mark.parametrize("v", SCENARIOS, ids=[v["name"] for v in SCENARIOS])
def test_vectors_refuse_their_illegal_actions(v):
    for bad in v["illegal"]:
        actions = [*v["actions"][: bad["after"]], bad["action"]]
        with pytest.raises(ReplayError) as exc:
            engine.replay(v["seed"], v["tiles"], actions, v["level"])
        assert (exc.value.code, exc.value.index) == (bad["code"], bad["after"])
