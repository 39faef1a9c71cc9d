"""Fixtures of the game's tests. Test data: ``tests/tilegame/game_factories.py`` (players
that play real Proof-of-Play batches) on top of ``tests/labels/factories.py``."""

from __future__ import annotations

import pytest

from tests.tilegame.game_factories import playable_group


@pytest.fixture
def small_boards(settings):
    """Two known images per attribute: atlases (and so each test) stay small."""
    settings.TILEGAME_IMAGES_PER_ATTRIBUTE = 2


@pytest.fixture
def group(robot):
    """A playable group with three known images per attribute and two open requests."""
    return playable_group(robot[0], per_attribute=3, requests=2)
