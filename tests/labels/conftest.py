"""Fixtures of the label system's tests. Test data: ``tests/labels/factories.py``."""

from __future__ import annotations

import pytest

from tests.labels.factories import platform_group


@pytest.fixture
def group(db):
    """A platform attribute group (stiffness: soft, medium, hard) with no labels yet."""
    return platform_group()


@pytest.fixture
def share_group(db):
    """A platform group that keeps seed 001's plain rule (``aggregation = "share"``)."""
    return platform_group(name="stiffness-share", aggregation="share")
