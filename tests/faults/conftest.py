"""Fixtures of the fault-injection suite (docs/faults.md).

Every test here runs against real PostgreSQL (``DATABASE_URL``), real ``redis-server``
processes of its own and real worker or gunicorn subprocesses; without PostgreSQL, Redis
(``REDIS_URL``, the sign that the services are there) or the ``redis-server`` binary the
whole directory is skipped with the reason. The tests are transactional (their modules
say so): the subprocesses see only committed data.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.faults.stack import (
    REDIS_SERVER,
    SWEEP_SECONDS,
    WEBHOOK_TIMEOUT,
    Receiver,
    RedisServer,
    Service,
    base_env,
)

_missing = [
    reason
    for reason, ok in (
        ("DATABASE_URL (PostgreSQL)", os.environ.get("DATABASE_URL", "").startswith("postgres")),
        ("REDIS_URL", bool(os.environ.get("REDIS_URL"))),
        ("the redis-server binary", REDIS_SERVER is not None),
    )
    if not ok
]


def pytest_collection_modifyitems(config, items):
    here = Path(__file__).parent
    for item in items:
        if here in Path(str(item.fspath)).parents:
            item.add_marker(pytest.mark.faults)
            item.add_marker(pytest.mark.postgres)
            item.add_marker(pytest.mark.redis)
            item.add_marker(pytest.mark.slow)
            if _missing:
                item.add_marker(
                    pytest.mark.skip(reason="the fault suite needs " + ", ".join(_missing))
                )


@pytest.fixture
def broker(settings) -> Iterator[RedisServer]:
    """A Redis of the test's own as the Celery broker of this process (the enqueues at
    commit go there) and of the subprocesses; tasks are not eager."""
    from crowdplatform.celery import app

    server = RedisServer()
    server.start()
    saved = (app.conf.broker_url, app.conf.task_always_eager, app.conf.broker_transport_options)

    def reset_pools() -> None:
        # kombu keeps its connection and producer pools in global registries keyed by the
        # connection: closing the app's pool alone leaves a closed pool there for the next
        # test's enqueue ("Acquire on closed pool"); reset clears the registries too
        from kombu import pools as kombu_pools

        if app._pool is not None:
            app._pool.force_close_all()
        app._pool = None
        app.amqp._producer_pool = None
        kombu_pools.reset()

    reset_pools()
    app.conf.broker_url = server.url
    app.conf.task_always_eager = False
    try:
        yield server
    finally:
        reset_pools()
        app.conf.broker_url, app.conf.task_always_eager, app.conf.broker_transport_options = saved
        server.stop()


@pytest.fixture
def receiver() -> Iterator[Receiver]:
    with Receiver() as r:
        yield r


@pytest.fixture
def worker_env(broker, tmp_path) -> dict[str, str]:
    return base_env(
        redis_url=broker.url,
        var_dir=tmp_path,
        WEBHOOK_SWEEP_SECONDS=str(SWEEP_SECONDS),
        WEBHOOK_TIMEOUT=str(WEBHOOK_TIMEOUT),
        WEBHOOK_ALLOW_PRIVATE_HOSTS="1",
    )


@pytest.fixture
def new_worker(worker_env, tmp_path) -> Iterator:
    """``new_worker()`` starts a Celery worker with its beat; all are stopped at the end."""
    from tests.faults.stack import celery_worker

    started: list[Service] = []

    def start() -> Service:
        n = len(started)  # each its own beat schedule: a killed beat may leave its file torn
        service = celery_worker(
            worker_env, tmp_path / f"worker{n}.log", tmp_path / f"beat-schedule{n}"
        )
        started.append(service)
        service.start()
        return service

    yield start
    for service in started:
        service.stop()
