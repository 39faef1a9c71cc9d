"""Test data of robot jobs: jobs through the service (as a trigger would make them)."""

from __future__ import annotations

import itertools
from typing import Any

from robots.jobs.models import RobotJob
from robots.jobs.services import job_create

_keys = itertools.count(1)


def job(
    client, kind: str = "build_model", payload: dict[str, Any] | None = None, **kwargs
) -> RobotJob:
    """A pending job of ``client`` with a fresh key (unless ``key`` is given)."""
    kwargs.setdefault("key", f"test-{next(_keys)}")
    made, _ = job_create(client=client, kind=kind, payload=payload or {"grid": [0] * 81}, **kwargs)
    return made
