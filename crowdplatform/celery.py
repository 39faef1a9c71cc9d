"""The Celery application.

House rules (ARCHITECTURE.md): JSON only, arguments are IDs, every task idempotent and
acknowledged late, time limits on by default, results ignored unless someone reads them.
Without REDIS_URL the settings make every task run eagerly in-process.
"""

import os

from celery import Celery

os.environ.setdefault("DJANGO_SETTINGS_MODULE", "crowdplatform.settings")

app = Celery("crowdplatform")
app.config_from_object("django.conf:settings", namespace="CELERY")
app.conf.update(
    task_serializer="json",
    result_serializer="json",
    accept_content=["json"],
    task_acks_late=True,
    task_reject_on_worker_lost=True,
    task_time_limit=300,
    task_soft_time_limit=240,
    task_ignore_result=True,
    worker_prefetch_multiplier=1,
    broker_connection_retry_on_startup=True,
    timezone="UTC",
)
app.autodiscover_tasks()


def beat_schedule() -> dict[str, dict]:
    """Every periodic task, in one place; periods come from settings (docs/settings.md)."""
    from django.conf import settings

    hits = float(settings.HITS_BEAT_SECONDS)
    return {
        "hits: expire overdue assignments": {"task": "hits.expire_assignments", "schedule": hits},
        "hits: auto-approve submitted work": {"task": "hits.auto_approve", "schedule": hits},
        "hits: finish expired campaigns": {"task": "hits.finish_campaigns", "schedule": hits},
        "hits: advance pipelines whose stage is complete": {
            "task": "hits.pipelines_sweep",
            "schedule": float(settings.PIPELINE_SWEEP_SECONDS),
        },
        "labels: re-estimate the matching constant c_m": {
            "task": "labels.matching_constant_estimate",
            "schedule": float(settings.LABELS_CM_ESTIMATE_SECONDS),
        },
        "tilegame: players' skill (Dawid-Skene over matches, honeypots)": {
            "task": "tilegame.player_skills_refresh",
            "schedule": float(settings.LABELS_SKILL_REFRESH_SECONDS),
        },
        "hits: workers' gold accuracy into their skill": {
            "task": "hits.worker_gold_refresh",
            "schedule": float(settings.LABELS_SKILL_REFRESH_SECONDS),
        },
        "webhooks: re-enqueue lost deliveries": {
            "task": "webhooks.sweep",
            "schedule": float(settings.WEBHOOK_SWEEP_SECONDS),
        },
        "jobs: return robot jobs with an expired lease to pending": {
            "task": "jobs.requeue_expired",
            "schedule": float(settings.ROBOT_JOB_SWEEP_SECONDS),
        },
        "jobs: create the jobs of triggers whose enqueue was lost": {
            "task": "jobs.dispatch_fired",
            "schedule": float(settings.ROBOT_JOB_SWEEP_SECONDS),
        },
    }


@app.on_after_configure.connect
def _beat(sender, **kwargs) -> None:
    sender.conf.beat_schedule = beat_schedule()
