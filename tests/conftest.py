"""Fixtures shared by every test package."""

from __future__ import annotations

import os

# MuJoCo picks its GL backend at first import: headless EGL (Mesa on the CPU) everywhere.
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest
from rest_framework.test import APIClient

from crowdplatform.celery import app as celery_app
from tests.factories import PASSWORD, UserFactory, robot_with_token


@pytest.fixture(autouse=True)
def _isolated_cache_media_and_eager_tasks(settings, tmp_path):
    """Each test starts with an empty cache (throttles, atlases) and its own media folder
    (uploads and demo files never land in var/), and runs Celery tasks in-process; the worker round-trip
    test switches eager mode off itself."""
    from django.core.cache import cache

    settings.MEDIA_ROOT = tmp_path / "media"
    settings.VAR_DIR = tmp_path  # e.g. load_demo's token file
    cache.clear()
    previous = celery_app.conf.task_always_eager
    celery_app.conf.task_always_eager = True
    yield
    celery_app.conf.task_always_eager = previous


@pytest.fixture
def password() -> str:
    return PASSWORD


@pytest.fixture
def worker(db):
    return UserFactory(username="alice")


@pytest.fixture
def stranger(db):
    return UserFactory(username="mallory")


@pytest.fixture
def worker_client(worker) -> APIClient:
    client = APIClient()
    client.force_login(worker)
    return client


@pytest.fixture
def anon_client() -> APIClient:
    return APIClient()


@pytest.fixture
def robot(db):
    """A robot client and its raw token."""
    return robot_with_token(name="robot-a")


@pytest.fixture
def robot_api(robot) -> APIClient:
    client = APIClient()
    client.credentials(HTTP_AUTHORIZATION=f"Token {robot[1]}")
    return client


@pytest.fixture
def other_robot_api(db) -> APIClient:
    """A second, unrelated robot client: it must never see robot-a's objects."""
    _, raw = robot_with_token(name="robot-b")
    client = APIClient()
    client.credentials(HTTP_AUTHORIZATION=f"Token {raw}")
    return client
