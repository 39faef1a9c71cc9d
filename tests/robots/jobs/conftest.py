"""Fixtures of the robot-job tests. Test data: ``tests/robots/jobs/factories.py``."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _lease_settings(settings):
    """The documented defaults, pinned so a test's arithmetic does not depend on an
    operator's environment."""
    settings.ROBOT_JOB_LEASE_SECONDS = 300
    settings.ROBOT_JOB_MAX_LEASE_SECONDS = 3600
    settings.ROBOT_JOB_MAX_ATTEMPTS = 5
