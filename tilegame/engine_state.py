# mypy: disallow-untyped-defs, disallow-incomplete-defs, disallow-any-generics
# mypy: warn-return-any, no-implicit-reexport, strict-equality, disallow-untyped-calls
"""State, generator, level table and canonical JSON of the tile game (PURE: no Django).

Split out of ``tilegame.engine`` (whose docstring pins every rule) to keep both modules
short; import the public names from ``tilegame.engine``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, fields
from typing import Any, Final, TypedDict

COLS: Final = 8
ROWS: Final = 10
CELLS: Final = COLS * ROWS
UNKNOWN: Final = -1
EMPTY: Final = -1
UNKNOWN_CAP: Final = 4
MATCH_BONUS: Final = 15
MAX_AUTO_SHUFFLES: Final = 8
MAX_REGENERATIONS: Final = 2
MAX_TILES: Final = 256
MAX_ATTRIBUTE: Final = 65535
MAX_LEVEL: Final = 9999
TRAINING_LEVELS: Final = 2
PLAYING: Final = 0
CLEARED: Final = 1
OVER: Final = 2
STATE_VERSION: Final = 1
MASK32: Final = 0xFFFFFFFF

# (target score, error limit) for levels 1..10; levels <= TRAINING_LEVELS are training.
LEVEL_TABLE: Final[tuple[tuple[int, int], ...]] = (
    (200, 6),
    (300, 5),
    (400, 5),
    (500, 4),
    (600, 4),
    (750, 3),
    (900, 3),
    (1050, 2),
    (1200, 2),
    (1400, 1),
)
# name -> (unlocked at level, uses per level, cost in points)
BOOSTERS: Final[dict[str, tuple[int, int, int]]] = {
    "shuffle": (3, 2, 0),
    "reload": (4, 1, 0),
    "remove": (5, 1, 20),
}
BOOSTER_NAMES: Final = ("reload", "remove", "shuffle")


class ReplayError(ValueError):
    """An illegal action or input: the submission is refused. ``index``: failing action."""

    def __init__(self, code: str, detail: str = "", index: int | None = None) -> None:
        self.code = code
        self.detail = detail
        self.index = index
        super().__init__(f"{code}: {detail}" if detail else code)


class Match(TypedDict):
    tile: int
    attribute: int
    cell: list[int]


class ActionResult(TypedDict):
    ok: bool
    kind: str
    reason: str | None
    cells: list[list[int]]
    points: int
    match: Match | None
    events: list[str]


def mulberry32(state: int) -> tuple[int, int]:
    """One Mulberry32 step: ``(new_state, output)``, both unsigned 32-bit."""
    state = (state + 0x6D2B79F5) & MASK32
    t = state
    t = ((t ^ (t >> 15)) * (t | 1)) & MASK32
    t = (t ^ ((t + (((t ^ (t >> 7)) * (t | 61)) & MASK32)) & MASK32)) & MASK32
    return state, (t ^ (t >> 14)) & MASK32


def generator_outputs(seed: int, count: int) -> list[int]:
    """The first ``count`` outputs of Mulberry32 seeded with ``seed``."""
    out = []
    for _ in range(count):
        seed, u = mulberry32(seed)
        out.append(u)
    return out


def level_row(level: int) -> tuple[int, int]:
    if level <= len(LEVEL_TABLE):
        return LEVEL_TABLE[level - 1]
    return LEVEL_TABLE[-1][0] + 200 * (level - len(LEVEL_TABLE)), LEVEL_TABLE[-1][1]


def level_info(level: int) -> dict[str, Any]:
    """Target, error limit, training flag and unlocked boosters ``{name: uses}`` of a level."""
    target, limit = level_row(level)
    boosters = {n: BOOSTERS[n][1] for n in BOOSTER_NAMES if level >= BOOSTERS[n][0]}
    return {
        "level": level,
        "target": target,
        "error_limit": limit,
        "training": level <= TRAINING_LEVELS,
        "boosters": boosters,
    }


def chain_points(length: int, matched: bool) -> int:
    """Points of a cleared chain of ``length`` cells."""
    return 10 * length + 5 * (length - 3) ** 2 + (MATCH_BONUS if matched else 0)


@dataclass(slots=True)
class GameState:
    """The whole game, integers only; field names are the JSON keys."""

    seed: int
    rng: int
    tiles: list[int]
    board: list[int]
    level: int
    phase: int
    score: int
    total: int
    errors: int
    used: dict[str, int]
    moves: int
    matches: int
    reshuffles: int

    def copy(self) -> GameState:
        return GameState(
            self.seed,
            self.rng,
            list(self.tiles),
            list(self.board),
            self.level,
            self.phase,
            self.score,
            self.total,
            self.errors,
            dict(self.used),
            self.moves,
            self.matches,
            self.reshuffles,
        )

    def to_dict(self) -> dict[str, Any]:
        """The state as JSON-ready data (fresh lists; ``v`` is the format version)."""
        return {
            "seed": self.seed,
            "rng": self.rng,
            "tiles": list(self.tiles),
            "board": list(self.board),
            "level": self.level,
            "phase": self.phase,
            "score": self.score,
            "total": self.total,
            "errors": self.errors,
            "used": dict(self.used),
            "moves": self.moves,
            "matches": self.matches,
            "reshuffles": self.reshuffles,
            "v": STATE_VERSION,
        }

    def below(self, n: int) -> int:
        self.rng, u = mulberry32(self.rng)
        return (u * n) >> 32


def as_int(value: object) -> int | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return None


# Integral floats up to this size are integers in both engines (JS numbers are exact there).
_EXACT = 2**53


def normalise_action(value: Any) -> Any:
    """``value`` with every integral float (``3.0``) as an integer (``3``), at any depth.

    Both engines take ``3.0`` for ``3``; storing what was sent would keep ``3.0`` in the
    verified log and refuse a later resubmission that says ``3`` (``history_mismatch``).
    A float that is not integral (``2.5``, NaN, infinite, beyond 2**53) raises
    ``ReplayError("bad_action")``; booleans, strings and ``None`` are kept as they are.
    """
    kind = type(value)
    if kind is int or kind is str or kind is bool or value is None:
        return value
    if kind is float:
        if not (value.is_integer() and abs(value) <= _EXACT):  # NaN and inf are not integral
            raise ReplayError("bad_action", f"{value!r} is not an integer")
        return int(value)
    if isinstance(value, dict):
        return {k: normalise_action(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [normalise_action(v) for v in value]
    return value


def check_tiles(tiles: object) -> list[int]:
    if not isinstance(tiles, list | tuple) or not 1 <= len(tiles) <= MAX_TILES:
        raise ReplayError("bad_tileset", f"a list of 1..{MAX_TILES} codes")
    if (
        all(type(v) is int for v in tiles)
        and min(tiles) >= UNKNOWN
        and max(tiles) <= MAX_ATTRIBUTE
        and max(tiles) != UNKNOWN
    ):
        return list(tiles)  # the common case: plain integers in range, one known at least
    out = []
    for code in tiles:
        v = as_int(code)
        if v is None or not UNKNOWN <= v <= MAX_ATTRIBUTE:
            raise ReplayError("bad_tileset", f"bad code {code!r}")
        out.append(v)
    if all(v == UNKNOWN for v in out):
        raise ReplayError("bad_tileset", "no known tile")
    return out


def encode_tiles(tiles: list[dict[str, Any]]) -> tuple[list[int], list[str]]:
    """``[{"attribute": name} | {"token": t}]`` -> (codes, attribute names by id)."""
    names: list[str] = []
    codes = []
    for tile in tiles:
        if "attribute" in tile:
            name = str(tile["attribute"])
            if name not in names:
                names.append(name)
            codes.append(names.index(name))
        else:
            codes.append(UNKNOWN)
    return codes, names


def canonical_json(value: object) -> str:
    """Sorted keys, no spaces: the text both engines produce byte for byte."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


_INDEX_TEXT: Final = tuple(str(i) for i in range(MAX_TILES))


def state_to_json(state: GameState) -> str:
    """``canonical_json(state.to_dict())``, formatted directly (keys in sorted order).

    Board cells (0..255) come from a table of their texts, other values from ``int.__repr__``;
    a value that is not an integer makes it fall back to the general encoder (booleans,
    which the engine never stores, would print as 0/1 here).
    """
    u, num, board = state.used, int.__repr__, state.board
    try:
        if len(u) == len(BOOSTER_NAMES) and min(board) >= 0:
            return (
                f'{{"board":[{",".join(map(_INDEX_TEXT.__getitem__, board))}],'
                f'"errors":{num(state.errors)},"level":{num(state.level)},'
                f'"matches":{num(state.matches)},"moves":{num(state.moves)},'
                f'"phase":{num(state.phase)},"reshuffles":{num(state.reshuffles)},'
                f'"rng":{num(state.rng)},"score":{num(state.score)},"seed":{num(state.seed)},'
                f'"tiles":[{",".join(map(num, state.tiles))}],"total":{num(state.total)},'
                f'"used":{{"reload":{num(u["reload"])},"remove":{num(u["remove"])},'
                f'"shuffle":{num(u["shuffle"])}}},"v":{STATE_VERSION}}}'
            )
    except (TypeError, KeyError, IndexError, ValueError):
        pass  # not plain integers (or an empty board): the general encoder says what it is
    return canonical_json(state.to_dict())


def digest(state: GameState) -> str:
    """SHA-256 hex of the canonical state JSON."""
    return hashlib.sha256(state_to_json(state).encode("ascii")).hexdigest()


_STATE_KEYS: Final = {f.name for f in fields(GameState)} | {"v"}
_NUMBER_KEYS: Final = tuple(sorted(_STATE_KEYS - {"board", "tiles", "used"}))


def state_from_json(text: str) -> GameState:
    """Restore a state saved with ``state_to_json``; raise ``ReplayError("bad_state")``."""
    try:
        d = json.loads(text)
    except ValueError as exc:
        raise ReplayError("bad_state", "not JSON") from exc
    if not isinstance(d, dict) or d.keys() != _STATE_KEYS or d["v"] != STATE_VERSION:
        raise ReplayError("bad_state", "wrong keys or version")
    nums: dict[str, int] = {}
    for key in _NUMBER_KEYS:
        v = d[key]
        if type(v) is not int:
            v = as_int(v)
        if v is None or v < 0:
            raise ReplayError("bad_state", f"{key} must be a non-negative integer")
        nums[key] = v
    tiles = check_tiles(d["tiles"])
    board, used = d["board"], d["used"]
    if not isinstance(board, list) or len(board) != CELLS:
        raise ReplayError("bad_state", "board must hold 80 tile indices")
    if set(map(type, board)) != {int}:  # not plain integers: convert what can be
        board = [as_int(t) for t in board]
        if None in board:
            raise ReplayError("bad_state", "board must hold 80 tile indices")
    if min(board) < 0 or max(board) >= len(tiles):
        raise ReplayError("bad_state", "board must hold 80 tile indices")
    if not isinstance(used, dict) or used.keys() != set(BOOSTER_NAMES):
        raise ReplayError("bad_state", "used must name every booster")
    uses = {n: as_int(used[n]) for n in BOOSTER_NAMES}
    if (
        any(u is None or u < 0 for u in uses.values())
        or nums["seed"] > MASK32
        or nums["rng"] > MASK32
        or not 1 <= nums["level"] <= MAX_LEVEL
        or nums["phase"] > OVER
    ):
        raise ReplayError("bad_state", "a value is out of range")
    nums.pop("v")
    used_ints = {n: u for n, u in uses.items() if u is not None}
    return GameState(tiles=tiles, board=list(board), used=used_ints, **nums)
