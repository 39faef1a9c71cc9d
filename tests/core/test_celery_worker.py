"""A real Celery worker consuming Redis runs a task end to end."""

import os

import pytest

from crowdplatform.celery import app
from crowdplatform.tasks import ping

needs_redis = pytest.mark.skipif(
    not os.environ.get("REDIS_URL"), reason="REDIS_URL is unset: no broker for a real worker"
)


@needs_redis
def test_ping_round_trip_through_a_real_worker(settings):
    from celery.contrib.testing.worker import start_worker

    app.conf.task_always_eager = False
    with start_worker(app, pool="solo", perform_ping_check=False, shutdown_timeout=10):
        result = ping.delay("hello from the test")
        assert result.get(timeout=20) == "hello from the test"


def test_celery_defaults_follow_the_house_rules():
    conf = app.conf
    assert conf.task_serializer == "json"
    assert conf.accept_content == ["json"]
    assert conf.task_acks_late is True
    assert conf.task_time_limit and conf.task_soft_time_limit
