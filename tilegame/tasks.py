"""Celery tasks of the game.

``player_skills_refresh``   periodic (``LABELS_SKILL_REFRESH_SECONDS``, default 300 s,
                            scheduled in ``crowdplatform.celery``): players' skill from
                            their matches and honeypots (:mod:`tilegame.skills`).
"""

from __future__ import annotations

from celery import shared_task


@shared_task(
    name="tilegame.player_skills_refresh",
    bind=True,
    acks_late=True,
    time_limit=300,
    soft_time_limit=240,
    ignore_result=True,
)
def player_skills_refresh(self) -> int:
    from tilegame.skills import player_skills_refresh as refresh

    return refresh()
