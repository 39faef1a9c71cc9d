"""Fixtures of the goal-model tests: every test starts with empty model and pool caches."""

from __future__ import annotations

import pytest

from robots.learning import selectors


@pytest.fixture(autouse=True)
def _fresh_caches():
    selectors.clear_caches()
    yield
    selectors.clear_caches()
