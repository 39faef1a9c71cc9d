"""The beat schedule lives in one place and every task it (or a service) names exists."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

PROBE = """
import json, os
os.environ.setdefault("DJANGO_SETTINGS_MODULE", "crowdplatform.settings")
import django
django.setup()
from crowdplatform.celery import app, beat_schedule
print(json.dumps({"tasks": sorted(app.tasks), "beat": {k: v["task"] for k, v in beat_schedule().items()}}))
"""


def test_a_web_process_knows_every_task_by_name():
    """Services enqueue by name; in a fresh web process (no tasks module imported by hand)
    each named task must already be registered, or eager mode would send it to a broker."""
    out = subprocess.run(
        [sys.executable, "-c", PROBE], cwd=ROOT, capture_output=True, text=True, check=True
    )
    seen = json.loads(out.stdout.strip().splitlines()[-1])
    named_by_services = {"webhooks.deliver", "learning.train_goal_model"}
    assert named_by_services <= set(seen["tasks"])
    assert set(seen["beat"].values()) <= set(seen["tasks"])
    assert {"webhooks.sweep", "labels.matching_constant_estimate", "hits.auto_approve"} <= set(
        seen["beat"].values()
    )


def test_beat_periods_come_from_settings(settings):
    from crowdplatform.celery import beat_schedule

    settings.WEBHOOK_SWEEP_SECONDS = 42.0
    assert beat_schedule()["webhooks: re-enqueue lost deliveries"]["schedule"] == 42.0


def test_the_visibility_timeout_outlasts_every_task_and_countdown(settings):
    """A task taken by a worker that dies is redelivered after the visibility timeout; one
    redelivered while it still runs (or still waits out its countdown) would run twice."""
    from crowdplatform.celery import app

    timeout = settings.CELERY_BROKER_TRANSPORT_OPTIONS["visibility_timeout"]
    for name, task in app.tasks.items():
        if name.startswith("celery."):
            continue
        limit = task.time_limit or app.conf.task_time_limit
        assert limit < timeout, name
        backoff = getattr(task, "retry_backoff_max", 0) or 0
        assert backoff <= settings.CELERY_TASK_MAX_COUNTDOWN < timeout, name
    assert timeout > settings.IMITATION_TRAIN_TIME_LIMIT
    assert timeout <= 3600  # not kombu's one-hour default
