"""The tile-matching game's rules (PURE: no Django). ``static/tilegame/engine.js`` is the same
rules in JavaScript; the shared vectors in ``tests/vectors/`` prove the two equal.

Every choice below is pinned; engine.js implements each of them as written. Integer
arithmetic only.

Generator
    Mulberry32 on a 32-bit state, masked to 32 bits after every add and multiply. The state
    starts at the session seed (an integer 0 <= seed < 2**32). ``below(n)`` draws one output
    ``u`` and returns ``(u * n) >> 32`` (JS ``Math.floor(u * n / 4294967296)``), n <= 2**21.
    The generator is never reseeded: levels, refills, reloads and shuffles all continue it.

Tile set
    A list of integer codes, one per tile: ``code >= 0`` is a known tile of attribute id
    ``code`` (0..65535), ``-1`` (``UNKNOWN``) is an unknown tile. 1..256 tiles, at least one
    known. Board cells hold tile *indices* into this list. ``encode_tiles`` turns the server's
    ``[{"attribute": name} | {"token": t}, ...]`` into codes (ids in order of first appearance).

Drawing a tile
    Training level: ``known[below(len(known))]`` where ``known`` lists the known tile indices
    in ascending order (unknown tiles are filtered out, never drawn). Other levels: ``t =
    below(len(tiles))``; if ``t`` is unknown and the board already holds ``UNKNOWN_CAP`` (4)
    unknown cells, one more draw replaces it: ``known[below(len(known))]``.

Board
    8 columns x 10 rows; ``board[row * 8 + col]``, row 0 at the top; actions name cells as
    ``[col, row]``. A new board is filled row-major (row 0 left to right, then row 1, ...).
    After a clear, the remaining tiles of each column fall to the bottom keeping their order;
    then the empty cells are filled column by column (left to right), each top to bottom.

Chains
    ``{"type": "chain", "cells": [[col, row], ...]}``. *Legal*: 3..80 cells, each a pair of
    integers inside the board, all distinct, each 8-neighbour-adjacent to the previous one.
    A legal chain *clears* iff it holds at least one known tile, at most one unknown cell, and
    all its known tiles share one attribute. With exactly one unknown cell it also yields a
    match ``{"tile": i, "attribute": a, "cell": [col, row]}``. A legal chain that does not
    clear is a *player error* (reason, first that applies: ``no_known``, ``too_many_unknown``,
    ``mixed_attributes``): errors += 1, nothing else changes.

Legal versus wrong
    An *illegal* action (malformed, geometrically impossible, booster locked or used up, game
    over, ...) raises ``ReplayError(code)``, leaves the state untouched, and makes the whole
    submission refused. A legal chain that does not clear is part of the game: it counts as
    a player error and replays like any other move. Codes, checked in this order: shape
    (``bad_action``; unknown booster name ``booster_unknown``), phase (``game_over``,
    ``level_cleared``, ``not_cleared``), then per type: chain ``too_short``, ``too_long``,
    then per cell in order ``bad_action`` (not a pair of integers), ``out_of_bounds``,
    ``repeated_cell``, ``not_adjacent``; booster ``booster_locked``, ``booster_used_up``,
    ``booster_unaffordable``, ``bad_tile``. Actions carry exactly the keys shown, no more.
    Integral floats (``2.0``) count as integers, booleans never do.

Scoring
    A cleared chain of L cells scores ``10 * L + 5 * (L - 3) ** 2``, plus ``MATCH_BONUS``
    (15) when it yields a match. ``score`` is the level's score, ``total`` the session's.

Levels (``LEVEL_TABLE``; level n > 10: target 1400 + 200 * (n - 10), error limit 1)
    level:  1    2    3    4    5    6    7    8     9     10
    target: 200  300  400  500  600  750  900  1050  1200  1400
    errors: 6    5    5    4    4    3    3    2     2     1
    Levels 1-2 are training (known tiles only). The level is cleared when score >= target
    (checked after the refill; phase becomes ``CLEARED``); it is lost when errors > error
    limit (phase ``OVER``: the session's game has ended, every further action is refused).
    In phase ``CLEARED`` only ``{"type": "next"}`` is legal: it starts level + 1 with score,
    errors and booster uses reset and a new board from the generator (``total`` is kept).

Boosters (``{"type": "booster", "name": ...}``; uses are per level; cost is deducted from
the level score and must be affordable)
    shuffle: unlocked at level 3, 2 uses, cost 0 - Fisher-Yates the current board.
    reload:  unlocked at level 4, 1 use,  cost 0 - a new board, filled as at level start.
    remove:  unlocked at level 5, 1 use,  cost 20 - ``"tile": i`` clears every cell holding
             tile index i (i must be on the board), then gravity and refill. No points, no
             match, never clears the level.

Fisher-Yates
    For i from 79 down to 1: j = below(i + 1); swap board[i] and board[j].

Staying playable
    After every board change (new level, refill, booster) the engine checks that some chain
    clears (any clearing chain has a clearing 3-cell prefix, so 3-cell chains suffice). If
    none does: up to 8 automatic Fisher-Yates shuffles (event ``reshuffled`` each), then up
    to 2 regenerations (a new row-major fill, event ``regenerated`` each), then a repair:
    cells (0,9), (1,9), (2,9) get the lowest known tile index (event ``repaired``). Skipped
    when the level was just cleared (``next`` makes a new board anyway).

State (``state_to_json``: canonical JSON, sorted keys, no spaces, integers only)
    {"board": [80 tile indices], "errors", "level", "matches" (session total), "moves"
    (legal actions applied), "phase" (0 playing, 1 cleared, 2 over), "reshuffles" (automatic,
    session total), "rng" (generator state), "score", "seed", "tiles": [codes], "total",
    "used": {"reload", "remove", "shuffle"}, "v": 1}
    ``digest(state)`` is the SHA-256 hex of that text (engine.js carries its own SHA-256).

Results (``apply`` returns, JSON-serialisable)
    {"ok": bool (false only for a player error), "kind": "clear" | "error" | "booster" |
    "next", "reason": None | player-error reason, "cells": [[col, row], ...] cleared (chain
    order; row-major for remove), "points": score change, "match": None | {...}, "events":
    [...] in order, from "level_cleared", "level_lost", "level_started", "reshuffled",
    "regenerated", "repaired"}

``apply`` mutates the state in place (validating everything first); ``replay`` works on a
copy. Incremental replay: keep ``state_to_json`` of the last verified state and call
``replay(seed, tiles, new_actions, from_state=state_from_json(text))``.

Layout: constants, generator, level table, ``GameState`` and canonical JSON live in
``tilegame/engine_state.py`` (also PURE); import every public name from here.

Speed (the server replays every submitted action): the rules above are what counts; the
code takes shortcuts with the same outcome. Per tile set, tables are built once and cached
(``_Tiles``). The generator is inlined; for runs of 32 draws or more (new boards,
shuffles) it is evaluated in numpy uint64 lanes, the state after k steps being
``seed + k * 0x6D2B79F5``. A refill's draws are taken before the holes are made (they
depend on the board only through its unknown count, which is counted only once an unknown
tile is drawn). "Some chain clears" looks at the top row cell by cell, then at the whole
board at once in byte lanes of one integer (``_playable_lanes``). The state text is
formatted directly. ``tests/tilegame/test_engine_reference.py`` holds these to slow
references; ``bench/bench_engine.py`` measures them against engine.js under node.
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np
import numpy.typing as npt

from tilegame.engine_state import (
    BOOSTER_NAMES,
    BOOSTERS,
    CELLS,
    CLEARED,
    COLS,
    EMPTY,
    LEVEL_TABLE,
    MASK32,
    MATCH_BONUS,
    MAX_AUTO_SHUFFLES,
    MAX_LEVEL,
    MAX_REGENERATIONS,
    MAX_TILES,
    OVER,
    PLAYING,
    ROWS,
    TRAINING_LEVELS,
    UNKNOWN,
    UNKNOWN_CAP,
    ActionResult,
    GameState,
    Match,
    ReplayError,
    as_int,
    canonical_json,
    chain_points,
    check_tiles,
    digest,
    encode_tiles,
    generator_outputs,
    level_info,
    level_row,
    mulberry32,
    normalise_action,
    state_from_json,
    state_to_json,
)

__all__ = [
    "BOOSTERS",
    "CELLS",
    "COLS",
    "LEVEL_TABLE",
    "MATCH_BONUS",
    "ROWS",
    "UNKNOWN",
    "UNKNOWN_CAP",
    "ActionResult",
    "GameState",
    "Match",
    "ReplayError",
    "apply",
    "canonical_json",
    "chain_points",
    "digest",
    "encode_tiles",
    "generator_outputs",
    "has_valid_chain",
    "level_info",
    "mulberry32",
    "new_game",
    "normalise_action",
    "replay",
    "state_from_json",
    "state_to_json",
    "valid_chains",
]


def _neighbours(i: int) -> tuple[int, ...]:
    c, r = i % COLS, i // COLS
    out = []
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if (dc or dr) and 0 <= c + dc < COLS and 0 <= r + dr < ROWS:
                out.append((r + dr) * COLS + c + dc)
    return tuple(out)


NEIGHBOURS: Final = tuple(_neighbours(i) for i in range(CELLS))
# Hot-path tables: adjacency as sets, every unordered neighbour pair (a < b) of each middle
# cell in valid_chains order, the [col, row] of a cell index and the 8 columns as slices.
_ADJACENT: Final = tuple(frozenset(nb) for nb in NEIGHBOURS)
_PAIRS: Final = tuple(
    tuple((nb[x], nb[y]) for x in range(len(nb)) for y in range(x + 1, len(nb)))
    for nb in NEIGHBOURS
)
_XY: Final = tuple((i % COLS, i // COLS) for i in range(CELLS))
_COLUMN: Final = tuple(slice(c, CELLS, COLS) for c in range(COLS))
_STEP: Final = 0x6D2B79F5  # Mulberry32's increment (the generator is inlined below)
_LONG_RUN: Final = 32  # from this many draws on, the generator runs in numpy lanes
_RUN: Final = np.arange(1, 2 * CELLS + 1, dtype=np.uint64) * np.uint64(_STEP)
_SHUFFLE_SIZES: Final = np.arange(CELLS, 1, -1, dtype=np.uint64)  # i + 1 for i = 79..1
_M64, _S1, _S7, _S14, _S15, _S32, _S61 = (np.uint64(v) for v in (MASK32, 1, 7, 14, 15, 32, 61))


class _Tiles:
    """What the hot paths need of one tile set, computed once per replay.

    ``known``: known tile indices ascending; ``unknown``: 1 for an unknown tile index, 0 for
    a known one, plus a trailing 0 so that ``unknown[EMPTY]`` is 0. ``lanes``: three
    ``bytes.translate`` tables from tile index to one byte per cell for ``_playable_lanes``
    (the attribute's rank from 1 with unknown 0xFE, the same with unknown 0xFF, and 1 for
    unknown), or None when the tile set has more attributes than a byte can rank.
    """

    __slots__ = (
        "codes",
        "known",
        "known_array",
        "known_bytes",
        "lanes",
        "n_known",
        "n_tiles",
        "unknown",
    )

    def __init__(self, codes: list[int]) -> None:
        self.codes = list(codes)
        self.known = [i for i, code in enumerate(codes) if code != UNKNOWN]
        self.n_known = len(self.known)
        self.n_tiles = len(codes)
        self.unknown = [1 if code == UNKNOWN else 0 for code in codes] + [0]
        self.known_bytes = bytes(self.known)
        self.known_array = np.array(self.known, dtype=np.int64)
        rank = {a: k + 1 for k, a in enumerate(sorted({c for c in codes if c != UNKNOWN}))}
        self.lanes: tuple[bytes, bytes, bytes] | None = None
        if len(rank) <= 0xFD:
            pad = bytes(MAX_TILES - len(codes))
            self.lanes = (
                bytes(rank.get(c, 0xFE) for c in codes) + pad,
                bytes(rank.get(c, 0xFF) for c in codes) + pad,
                bytes(self.unknown[:-1]) + pad,
            )

    def unknown_on(self, board: list[int]) -> int:
        """How many cells of ``board`` (tile indices, no EMPTY) hold an unknown tile."""
        return len(bytes(board).translate(None, self.known_bytes))  # indices < MAX_TILES


_TABLES: dict[tuple[int, ...], _Tiles] = {}


def _tables(tiles: list[int]) -> _Tiles:
    key = tuple(tiles)
    tab = _TABLES.get(key)
    if tab is None:
        if len(_TABLES) >= 512:
            _TABLES.clear()
        tab = _TABLES[key] = _Tiles(list(key))
    return tab


def _outputs(s: int, count: int) -> npt.NDArray[np.uint64]:
    """The generator's next ``count`` outputs from state ``s``, at once: Mulberry32's state
    after k steps is ``s + k * step`` (mod 2**32); ``mulberry32`` applied to each, in uint64
    lanes (each product of two 32-bit values fits, and a wrapped sum keeps its low 32 bits)."""
    x = _RUN[:count] + np.uint64(s)
    x &= _M64
    t = x >> _S15
    t ^= x
    x |= _S1
    t *= x
    t &= _M64
    y = t >> _S7
    y ^= t
    y *= t | _S61
    y += t
    y &= _M64
    t ^= y
    t ^= t >> _S14
    return t


def _draws(
    state: GameState, tab: _Tiles, count: int, unknown_on_board: int, leaving: int = 0
) -> list[int]:
    """``count`` tiles drawn one after the other (the generator is Mulberry32, inlined; see
    ``mulberry32``) while the board holds ``unknown_on_board`` unknown tiles, each drawn one
    adding to it. ``unknown_on_board < 0``: count them when first needed, as the unknown
    tiles of ``state.board`` (still whole) less the ``leaving`` unknown ones being cleared."""
    s, known, nk = state.rng, tab.known, tab.n_known
    if count >= _LONG_RUN:  # a new board (or a long clear): the outputs computed at once
        if state.level <= TRAINING_LEVELS:
            state.rng = (s + count * _STEP) & MASK32
            drawn: list[int] = tab.known_array[
                (_outputs(s, count) * np.uint64(nk)) >> _S32
            ].tolist()
            return drawn
        outs = _outputs(s, 2 * count)  # at most two draws per tile
        tiles = ((outs * np.uint64(tab.n_tiles)) >> _S32).tolist()
        knowns = ((outs * np.uint64(nk)) >> _S32).tolist()
        unknown, k = tab.unknown, 0
        out = []
        for _ in range(count):
            x = tiles[k]
            k += 1
            if unknown[x]:
                if unknown_on_board < 0:
                    unknown_on_board = tab.unknown_on(state.board) - leaving
                if unknown_on_board >= UNKNOWN_CAP:
                    x = known[knowns[k]]
                    k += 1
                else:
                    unknown_on_board += 1
            out.append(x)
        state.rng = (s + k * _STEP) & MASK32
        return out
    out = []
    if state.level <= TRAINING_LEVELS:
        for _ in range(count):
            s = (s + _STEP) & MASK32
            t = ((s ^ (s >> 15)) * (s | 1)) & MASK32
            t ^= (t + (t ^ (t >> 7)) * (t | 61)) & MASK32
            out.append(known[((t ^ (t >> 14)) * nk) >> 32])
    else:
        nt, unknown = tab.n_tiles, tab.unknown
        for _ in range(count):
            s = (s + _STEP) & MASK32
            t = ((s ^ (s >> 15)) * (s | 1)) & MASK32
            t ^= (t + (t ^ (t >> 7)) * (t | 61)) & MASK32
            x = ((t ^ (t >> 14)) * nt) >> 32
            if unknown[x]:
                if unknown_on_board < 0:
                    unknown_on_board = tab.unknown_on(state.board) - leaving
                if unknown_on_board >= UNKNOWN_CAP:
                    s = (s + _STEP) & MASK32
                    t = ((s ^ (s >> 15)) * (s | 1)) & MASK32
                    t ^= (t + (t ^ (t >> 7)) * (t | 61)) & MASK32
                    x = known[((t ^ (t >> 14)) * nk) >> 32]
                else:
                    unknown_on_board += 1
            out.append(x)
    state.rng = s
    return out


def _fill(state: GameState, tab: _Tiles) -> None:
    state.board[:] = _draws(state, tab, CELLS, 0)


def _clear(state: GameState, tab: _Tiles, cells: list[int], leaving: int) -> None:
    """Clear ``cells`` (``leaving`` of them unknown tiles), let the tiles above fall and refill
    the holes column by column (left to right), each top to bottom."""
    board = state.board
    # The refill's draws come first: they depend on the board only through its unknown count.
    new = _draws(state, tab, len(cells), -1, leaving)
    holes = [0] * COLS
    for i in cells:
        board[i] = EMPTY
        holes[i % COLS] += 1
    k = 0
    for c in range(COLS):
        h = holes[c]
        if h:
            col = _COLUMN[c]
            kept = board[col]  # the column top to bottom
            for _ in range(h):
                kept.remove(EMPTY)
            board[col] = new[k : k + h] + kept
            k += h


def _shuffle(state: GameState) -> None:
    board, s = state.board, state.rng
    js = ((_outputs(s, CELLS - 1) * _SHUFFLE_SIZES) >> _S32).tolist()
    state.rng = (s + (CELLS - 1) * _STEP) & MASK32
    for i, j in zip(range(CELLS - 1, 0, -1), js, strict=True):
        board[i], board[j] = board[j], board[i]


def _lane_masks(byte: int, cells: Any) -> int:
    return sum(byte << (8 * i) for i in cells)


# Byte-lane arithmetic on the board as one integer (cell i in byte i, little-endian): per
# direction d > 0 the shift, the lanes m whose neighbour m + d exists (high bit, low bit),
# and the lanes m whose neighbour m - d exists (low bit).
_L7E: Final = _lane_masks(0x7E, range(CELLS))
_L7F: Final = _lane_masks(0x7F, range(CELLS))
_L80: Final = _lane_masks(0x80, range(CELLS))
_LANE_STEPS: Final = tuple(
    (
        8 * d,
        _lane_masks(0x80, [m for m in range(CELLS) if m + d in _ADJACENT[m]]),
        _lane_masks(0x01, [m for m in range(CELLS) if m + d in _ADJACENT[m]]),
        _lane_masks(0x01, [m for m in range(CELLS) if m - d in _ADJACENT[m]]),
    )
    for d in (1, COLS - 1, COLS, COLS + 1)
)


def _playable_lanes(board: list[int], tab: _Tiles, lanes: tuple[bytes, bytes, bytes]) -> bool:
    """The whole-board ``has_valid_chain``: all 80 cells at once, one byte lane per cell.

    A chain with a known middle m clears iff m has two neighbours of its attribute, or one
    and an unknown neighbour: the per-cell counts of equal and of unknown neighbours are
    summed in byte lanes (equal lanes found as zero bytes of a XOR; unknown cells are 0xFE
    on one side and 0xFF on the other, so they never compare equal). A chain with an
    unknown middle needs two of its neighbours to share an attribute: checked per unknown
    cell (at most ``UNKNOWN_CAP`` after a refill, usually)."""
    raw = bytes(board)
    a = int.from_bytes(raw.translate(lanes[0]), "little")
    b = int.from_bytes(raw.translate(lanes[1]), "little")
    unknown_cells = raw.translate(lanes[2])
    u = int.from_bytes(unknown_cells, "little")
    same = near_unknown = 0
    for shift, ahead80, ahead01, behind01 in _LANE_STEPS:
        x = a ^ (b >> shift)  # lane m: zero iff m and m + d hold one attribute
        e = (~(((x & _L7F) + _L7F) | x) & ahead80) >> 7
        same += e + (e << shift)  # m + d is also a neighbour of its own neighbour m
        if u:
            near_unknown += ((u >> shift) & ahead01) + ((u << shift) & behind01)
    if ((same + _L7E) | ((same + _L7F) & (near_unknown + _L7F))) & _L80:
        return True
    if u:
        codes = tab.codes
        m = unknown_cells.find(1)
        while m >= 0:
            seen: list[int] = []
            for n in NEIGHBOURS[m]:
                c = codes[board[n]]
                if c != UNKNOWN:
                    if c in seen:
                        return True
                    seen.append(c)
            m = unknown_cells.find(1, m + 1)
    return False


def _playable(board: list[int], tab: _Tiles) -> bool:
    """``has_valid_chain`` of a board: most live boards show a chain in their top row, so
    look there cell by cell first, then test the whole board at once."""
    lanes = tab.lanes
    if lanes is not None:
        return _playable_scan(board, tab.codes, COLS) or _playable_lanes(board, tab, lanes)
    return _playable_scan(board, tab.codes, CELLS)


def _playable_scan(board: list[int], codes: list[int], cells: int) -> bool:
    """Whether a clearing chain has its middle among the first ``cells`` cells."""
    for m in range(cells):
        cm = codes[board[m]]
        if cm != UNKNOWN:
            same = unknown = 0
            for n in NEIGHBOURS[m]:
                c = codes[board[n]]
                if c == cm:
                    if same or unknown:
                        return True
                    same = 1
                elif c == UNKNOWN:
                    if same:
                        return True
                    unknown = 1
        else:
            seen: list[int] = []
            for n in NEIGHBOURS[m]:
                c = codes[board[n]]
                if c != UNKNOWN:
                    if c in seen:
                        return True
                    seen.append(c)
    return False


def has_valid_chain(state: GameState) -> bool:
    """Whether some chain on the board would clear."""
    return _playable(state.board, _tables(state.tiles))


def valid_chains(state: GameState, limit: int = 0) -> list[list[list[int]]]:
    """Every clearing 3-cell chain ``[a, m, b]`` (a < b as cell indices), ordered by m, a, b;
    at most ``limit`` of them when ``limit > 0``."""
    tiles = state.tiles
    codes = [tiles[t] for t in state.board]
    out: list[list[list[int]]] = []
    for m in range(CELLS):
        cm = codes[m]
        for a, b in _PAIRS[m]:
            ca, cb = codes[a], codes[b]
            # one attribute among the known, at most one unknown (so at least two known)
            if cm == UNKNOWN:
                ok = ca == cb != UNKNOWN
            elif ca == UNKNOWN:
                ok = cb == cm
            else:
                ok = ca == cm and cb in (cm, UNKNOWN)
            if ok:
                out.append([list(_XY[a]), list(_XY[m]), list(_XY[b])])
                if limit and len(out) >= limit:
                    return out
    return out


def _ensure_playable(state: GameState, tab: _Tiles, events: list[str]) -> None:
    if _playable(state.board, tab):
        return
    for _ in range(MAX_AUTO_SHUFFLES):
        _shuffle(state)
        state.reshuffles += 1
        events.append("reshuffled")
        if _playable(state.board, tab):
            return
    for _ in range(MAX_REGENERATIONS):
        _fill(state, tab)
        events.append("regenerated")
        if _playable(state.board, tab):
            return
    t = tab.known[0]
    for c in range(3):
        state.board[(ROWS - 1) * COLS + c] = t
    events.append("repaired")


def _start_level(state: GameState, level: int) -> None:
    state.level = level
    state.phase = PLAYING
    state.score = 0
    state.errors = 0
    state.used = dict.fromkeys(BOOSTER_NAMES, 0)


def new_game(seed: int, tiles: list[int], level: int = 1) -> GameState:
    """A new game at ``level``: the board is filled from ``seed``."""
    s = as_int(seed)
    if s is None or not 0 <= s <= MASK32:
        raise ReplayError("bad_seed", "an integer 0 <= seed < 2**32")
    lv = as_int(level)
    if lv is None or not 1 <= lv <= MAX_LEVEL:
        raise ReplayError("bad_level", f"an integer 1..{MAX_LEVEL}")
    codes = check_tiles(tiles)
    state = GameState(s, s, codes, [EMPTY] * CELLS, lv, PLAYING, 0, 0, 0, {}, 0, 0, 0)
    tab = _tables(codes)
    _start_level(state, lv)
    _fill(state, tab)
    _ensure_playable(state, tab, [])
    return state


def _check_phase(state: GameState, kind: str) -> None:
    if state.phase == OVER:
        raise ReplayError("game_over", "the game has ended")
    if kind == "next":
        if state.phase != CLEARED:
            raise ReplayError("not_cleared", "the level is still being played")
    elif state.phase == CLEARED:
        raise ReplayError("level_cleared", "the level is cleared: start the next one")


def _bad_keys(keys: tuple[str, ...]) -> ReplayError:
    return ReplayError("bad_action", f"keys must be {sorted(keys)}")


def _cell_index(cell: Any, k: int) -> int:
    """The index of chain cell ``k``, ``[col, row]`` (the general path of ``_chain_cells``)."""
    if not isinstance(cell, list | tuple) or len(cell) != 2:
        raise ReplayError("bad_action", f"cell {k} is not [col, row]")
    c, r = as_int(cell[0]), as_int(cell[1])
    if c is None or r is None:
        raise ReplayError("bad_action", f"cell {k} is not [col, row]")
    if not (0 <= c < COLS and 0 <= r < ROWS):
        raise ReplayError("out_of_bounds", f"cell {k} is outside the board")
    return r * COLS + c


def _chain_cells(cells: list[Any] | tuple[Any, ...]) -> list[int]:
    if len(cells) < 3:
        raise ReplayError("too_short", "a chain has at least 3 cells")
    if len(cells) > CELLS:
        raise ReplayError("too_long", f"a chain has at most {CELLS} cells")
    out: list[int] = []
    prev = -1
    for k, cell in enumerate(cells):
        # plain [int, int] inside the board: the common case, checked inline
        if type(cell) is list and len(cell) == 2:
            c, r = cell
            if type(c) is int and type(r) is int and 0 <= c < COLS and 0 <= r < ROWS:
                i = r * COLS + c
            else:
                i = _cell_index(cell, k)
        else:
            i = _cell_index(cell, k)
        if i in out:
            raise ReplayError("repeated_cell", f"cell {k} repeats")
        if prev >= 0 and i not in _ADJACENT[prev]:
            raise ReplayError("not_adjacent", f"cell {k} is not next to cell {k - 1}")
        out.append(i)
        prev = i
    return out


def _lose_a_life(state: GameState, reason: str) -> ActionResult:
    state.errors += 1
    events = []
    if state.errors > level_row(state.level)[1]:
        state.phase = OVER
        events.append("level_lost")
    return {
        "ok": False,
        "kind": "error",
        "reason": reason,
        "cells": [],
        "points": 0,
        "match": None,
        "events": events,
    }


def _apply_chain(state: GameState, tab: _Tiles, cells: list[int]) -> ActionResult:
    board = state.board
    tiles = tab.codes
    codes = [tiles[board[i]] for i in cells]
    n_unknown = codes.count(UNKNOWN)
    attrs = set(codes)
    attrs.discard(UNKNOWN)
    state.moves += 1
    if not attrs:
        return _lose_a_life(state, "no_known")
    if n_unknown > 1:
        return _lose_a_life(state, "too_many_unknown")
    if len(attrs) > 1:
        return _lose_a_life(state, "mixed_attributes")
    match: Match | None = None
    if n_unknown:
        i = cells[codes.index(UNKNOWN)]
        match = {"tile": board[i], "attribute": attrs.pop(), "cell": list(_XY[i])}
        state.matches += 1
    n = len(cells)
    points = 10 * n + 5 * (n - 3) ** 2 + (MATCH_BONUS if n_unknown else 0)  # chain_points
    state.score += points
    state.total += points
    _clear(state, tab, cells, n_unknown)
    events = []
    level = state.level
    target = LEVEL_TABLE[level - 1][0] if level <= len(LEVEL_TABLE) else level_row(level)[0]
    if state.score >= target:
        state.phase = CLEARED
        events.append("level_cleared")
    else:
        _ensure_playable(state, tab, events)
    return {
        "ok": True,
        "kind": "clear",
        "reason": None,
        "cells": [list(_XY[i]) for i in cells],
        "points": points,
        "match": match,
        "events": events,
    }


def _apply_booster(state: GameState, tab: _Tiles, action: dict[Any, Any]) -> ActionResult:
    name = action["name"]
    unlock, uses, cost = BOOSTERS[name]
    tile = -1
    if name == "remove":
        t = as_int(action.get("tile"))
        if t is None:
            raise ReplayError("bad_action", "remove needs an integer tile")
        tile = t
    _check_phase(state, "booster")
    if state.level < unlock:
        raise ReplayError("booster_locked", f"{name} unlocks at level {unlock}")
    if state.used[name] >= uses:
        raise ReplayError("booster_used_up", f"{name} has no uses left on this level")
    if state.score < cost:
        raise ReplayError("booster_unaffordable", f"{name} costs {cost} points")
    if name == "remove" and tile not in state.board:
        raise ReplayError("bad_tile", "that tile is not on the board")
    state.used[name] += 1
    state.score -= cost
    state.total -= cost
    state.moves += 1
    cleared: list[list[int]] = []
    if name == "shuffle":
        _shuffle(state)
    elif name == "reload":
        _fill(state, tab)
    else:
        cells = [i for i, t in enumerate(state.board) if t == tile]
        cleared = [list(_XY[i]) for i in cells]
        _clear(state, tab, cells, len(cells) * tab.unknown[tile])
    events: list[str] = []
    _ensure_playable(state, tab, events)
    return {
        "ok": True,
        "kind": "booster",
        "reason": None,
        "cells": cleared,
        "points": -cost,
        "match": None,
        "events": events,
    }


def _apply(state: GameState, tab: _Tiles, action: object) -> ActionResult:
    if not isinstance(action, dict):
        raise ReplayError("bad_action", "type must be chain, booster or next")
    kind = action.get("type")
    if kind == "chain":
        if len(action) != 2 or "cells" not in action:
            raise _bad_keys(("type", "cells"))
        cells = action["cells"]
        if type(cells) is not list and not isinstance(cells, list | tuple):
            raise ReplayError("bad_action", "cells must be a list")
        if state.phase != PLAYING:
            _check_phase(state, "chain")
        return _apply_chain(state, tab, _chain_cells(cells))
    if kind == "booster":
        name = action.get("name")
        if not isinstance(name, str):
            raise ReplayError("bad_action", "booster needs a name")
        if name not in BOOSTERS:
            raise ReplayError("booster_unknown", f"no booster {name!r}")
        if name == "remove":
            if len(action) != 3 or "name" not in action or "tile" not in action:
                raise _bad_keys(("type", "name", "tile"))
        elif len(action) != 2 or "name" not in action:
            raise _bad_keys(("type", "name"))
        return _apply_booster(state, tab, action)
    if kind != "next":
        raise ReplayError("bad_action", "type must be chain, booster or next")
    if len(action) != 1:
        raise _bad_keys(("type",))
    _check_phase(state, "next")
    state.moves += 1
    _start_level(state, state.level + 1)
    _fill(state, tab)
    events = ["level_started"]
    _ensure_playable(state, tab, events)
    return {
        "ok": True,
        "kind": "next",
        "reason": None,
        "cells": [],
        "points": 0,
        "match": None,
        "events": events,
    }


def apply(state: GameState, action: object) -> ActionResult:
    """Apply one action in place; raise ``ReplayError`` (state untouched) if it is illegal."""
    return _apply(state, _tables(state.tiles), action)


def replay(
    seed: int,
    tiles: list[int],
    actions: list[Any],
    level: int = 1,
    from_state: GameState | None = None,
) -> tuple[GameState, list[ActionResult]]:
    """Replay ``actions`` from a new game (or from a copy of ``from_state``, which must
    belong to ``seed`` and ``tiles``). Raises ``ReplayError`` with ``index`` set."""
    if from_state is None:
        state = new_game(seed, tiles, level)
    else:
        if from_state.seed != seed or from_state.tiles != check_tiles(tiles):
            raise ReplayError("state_mismatch", "the state belongs to another seed or tile set")
        state = from_state.copy()
    if not isinstance(actions, list | tuple):
        raise ReplayError("bad_action", "actions must be a list")
    tab = _tables(state.tiles)
    results = []
    for k, action in enumerate(actions):
        try:
            results.append(_apply(state, tab, action))
        except ReplayError as exc:
            exc.index = k
            raise
    return state, results
