"""HIT gold feeds the one worker reputation (:class:`~crowdplatform.accounts.models.WorkerSkill`).

:func:`worker_gold_refresh` (Celery beat ``hits.worker_gold_refresh``, every
``LABELS_SKILL_REFRESH_SECONDS``) counts each worker's gold answers and right ones over
every campaign and stores them; the stored reliability then combines them with the
game's honeypots and Dawid–Skene accuracy
(:func:`crowdplatform.accounts.services.skill_reliability`).
"""

from __future__ import annotations

from django.db.models import Count, Q

from crowdplatform.accounts.services import worker_skill_update
from hits.models import GoldResult


def worker_gold_refresh() -> int:
    """Store every worker's gold counts; returns the number of workers updated."""
    rows = GoldResult.objects.values("worker_id").annotate(
        seen=Count("id"), right=Count("id", filter=Q(correct=True))
    )
    n = 0
    for row in rows:
        worker_skill_update(
            user_id=row["worker_id"], gold_seen=row["seen"], gold_correct=row["right"]
        )
        n += 1
    return n
