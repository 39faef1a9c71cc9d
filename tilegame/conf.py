"""The game's tunable numbers, read from settings on every call (declared in settings.py).

==============================  =======  ===============================================
setting                         default  meaning
==============================  =======  ===============================================
TILEGAME_ATTRIBUTES_PER_GAME    5        a_g, attributes per session (seed 001 §4.1)
TILEGAME_IMAGES_PER_ATTRIBUTE   5        known images per attribute
TILEGAME_REQUESTS_PER_GAME      2        open label requests per session
TILEGAME_HONEYPOTS_PER_GAME     1        ground-truth images disguised as unknown
TILEGAME_MIN_ATTRIBUTES         2        a group needs this many playable attributes
TILEGAME_TILE_SIZE              128      atlas tile side in pixels
TILEGAME_ACTIONS_PER_SECOND     3        plausibility: verified actions may not exceed
TILEGAME_ACTION_BURST           40       burst + rate x seconds since the session began
TILEGAME_MAX_ACTIONS_PER_BATCH  500      actions in one submission (400 above)
TILEGAME_MAX_REFUSALS           10       refused submissions before the session closes
TILEGAME_START_LEVEL_CAP        3        a session starts at min(highest level, cap)
TILEGAME_LEVEL_XP               100      XP for clearing a level (plus the points)
==============================  =======  ===============================================
"""

from __future__ import annotations

from django.conf import settings


def _int(name: str, default: int) -> int:
    return int(getattr(settings, name))  # declared in settings.py; default kept for the table


def _float(name: str, default: float) -> float:
    return float(getattr(settings, name))


def attributes_per_game() -> int:
    return _int("TILEGAME_ATTRIBUTES_PER_GAME", 5)


def images_per_attribute() -> int:
    return _int("TILEGAME_IMAGES_PER_ATTRIBUTE", 5)


def requests_per_game() -> int:
    return _int("TILEGAME_REQUESTS_PER_GAME", 2)


def honeypots_per_game() -> int:
    return _int("TILEGAME_HONEYPOTS_PER_GAME", 1)


def min_attributes() -> int:
    return max(_int("TILEGAME_MIN_ATTRIBUTES", 2), 1)


def tile_size() -> int:
    return _int("TILEGAME_TILE_SIZE", 128)


def actions_per_second() -> float:
    return _float("TILEGAME_ACTIONS_PER_SECOND", 3.0)


def action_burst() -> int:
    return _int("TILEGAME_ACTION_BURST", 40)


def max_actions_per_batch() -> int:
    return _int("TILEGAME_MAX_ACTIONS_PER_BATCH", 500)


def max_refusals() -> int:
    return _int("TILEGAME_MAX_REFUSALS", 10)


def start_level_cap() -> int:
    return max(_int("TILEGAME_START_LEVEL_CAP", 3), 1)


def level_xp() -> int:
    return _int("TILEGAME_LEVEL_XP", 100)
