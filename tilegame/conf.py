"""The game's tunable numbers, read from settings on every call (declared in settings.py).

==============================  =======  ===============================================
setting                         default  meaning
==============================  =======  ===============================================
TILEGAME_ATTRIBUTES_PER_GAME    5        a_g, attributes per session (seed 001 §4.1)
TILEGAME_IMAGES_PER_ATTRIBUTE   5        known images per attribute
TILEGAME_REQUESTS_PER_GAME      2        open label requests per session
TILEGAME_HONEYPOTS_PER_GAME     2        honeypots per session past the training levels
TILEGAME_HONEYPOTS_IN_TRAINING  1        honeypots per session starting in training
TILEGAME_HONEYPOT_SHARE         0.25     ground truth held back per attribute for them
TILEGAME_MIN_ATTRIBUTES         2        a group needs this many playable attributes
TILEGAME_TILE_SIZE              128      atlas tile side in pixels
TILEGAME_ACTIONS_PER_SECOND     3        move budget: a token bucket refilled at this rate
TILEGAME_ACTION_BURST           40       ... holding at most this many actions (no banking)
TILEGAME_MAX_ACTIONS_PER_BATCH  500      actions in one submission (400 above)
TILEGAME_MAX_REFUSALS           10       refused submissions before the session closes
TILEGAME_START_LEVEL_CAP        3        a session starts at min(highest level, cap)
TILEGAME_LEVEL_XP               100      XP for clearing a level (plus the points)
==============================  =======  ===============================================
"""

from __future__ import annotations

from django.conf import settings


def attributes_per_game() -> int:
    return int(settings.TILEGAME_ATTRIBUTES_PER_GAME)


def images_per_attribute() -> int:
    return int(settings.TILEGAME_IMAGES_PER_ATTRIBUTE)


def requests_per_game() -> int:
    return int(settings.TILEGAME_REQUESTS_PER_GAME)


def honeypots_per_game() -> int:
    return max(int(settings.TILEGAME_HONEYPOTS_PER_GAME), 1)


def honeypots_in_training() -> int:
    return max(int(settings.TILEGAME_HONEYPOTS_IN_TRAINING), 1)


def honeypot_share() -> float:
    return min(max(float(settings.TILEGAME_HONEYPOT_SHARE), 0.0), 0.9)


def min_attributes() -> int:
    return max(int(settings.TILEGAME_MIN_ATTRIBUTES), 1)


def tile_size() -> int:
    return int(settings.TILEGAME_TILE_SIZE)


def actions_per_second() -> float:
    return float(settings.TILEGAME_ACTIONS_PER_SECOND)


def action_burst() -> int:
    return int(settings.TILEGAME_ACTION_BURST)


def max_actions_per_batch() -> int:
    return int(settings.TILEGAME_MAX_ACTIONS_PER_BATCH)


def max_refusals() -> int:
    return int(settings.TILEGAME_MAX_REFUSALS)


def start_level_cap() -> int:
    return max(int(settings.TILEGAME_START_LEVEL_CAP), 1)


def level_xp() -> int:
    return int(settings.TILEGAME_LEVEL_XP)
