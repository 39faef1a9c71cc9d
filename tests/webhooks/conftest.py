"""Fixtures of the webhook tests (label webhooks need a group). Test data: tests/labels/factories.py."""

from __future__ import annotations

import pytest

from tests.labels.factories import platform_group


@pytest.fixture
def group(db):
    """A platform attribute group (stiffness: soft, medium, hard) with no labels yet."""
    return platform_group()
