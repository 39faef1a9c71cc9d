"""Qualification tests: a worker answers the multiple-choice questions and is graded."""

from __future__ import annotations

from typing import Any

from django.db import transaction
from django.db.models import F
from django.utils import timezone

from hits.exceptions import HitRefused
from hits.models import QualificationScore, QualificationType


def qualification_retake_check(*, qualification_type: QualificationType, worker: Any, now=None):
    """Refuse (HitRefused "retake") if the worker may not take the test (again) now."""
    now = now or timezone.now()
    previous = QualificationScore.objects.filter(
        qualification_type=qualification_type, worker=worker
    ).first()
    if previous is None:
        return
    if previous.passed:
        raise HitRefused("retake", f"You already passed “{qualification_type.name}”.")
    if qualification_type.retake_delay is None:
        raise HitRefused("retake", f"“{qualification_type.name}” cannot be retaken.")
    allowed_at = previous.taken_at + qualification_type.retake_delay
    if allowed_at > now:
        raise HitRefused(
            "retake",
            f"You can retake “{qualification_type.name}” after "
            f"{timezone.localtime(allowed_at):%Y-%m-%d %H:%M %Z}.",
        )


@transaction.atomic
def qualification_test_grade(
    *, qualification_type: QualificationType, worker: Any, choices: dict[int, int], now=None
) -> QualificationScore:
    """Grade a test attempt: ``choices`` maps question id -> chosen option index.

    The score is the percentage of questions answered right (unanswered = wrong); the
    qualification is granted when the score reaches the pass mark.
    """
    now = now or timezone.now()
    QualificationType.objects.select_for_update().get(pk=qualification_type.pk)
    qualification_retake_check(qualification_type=qualification_type, worker=worker, now=now)
    questions = list(qualification_type.questions.all())
    if not questions:
        raise HitRefused("closed", f"“{qualification_type.name}” has no questions yet.")
    right = sum(1 for q in questions if choices.get(q.pk) == q.correct_choice)
    score = round(100 * right / len(questions))
    passed = score >= qualification_type.pass_mark
    updated = QualificationScore.objects.filter(
        qualification_type=qualification_type, worker=worker
    ).update(score=score, passed=passed, taken_at=now, attempts=F("attempts") + 1)
    if not updated:
        QualificationScore.objects.create(
            qualification_type=qualification_type,
            worker=worker,
            score=score,
            passed=passed,
            taken_at=now,
        )
    return QualificationScore.objects.get(qualification_type=qualification_type, worker=worker)


def qualification_score_grant(
    *, qualification_type: QualificationType, worker: Any, score: int, now=None
) -> QualificationScore:
    """A requester sets a worker's score by hand (e.g. from an earlier campaign)."""
    if not 0 <= score <= 100:
        raise ValueError("a score is a percentage, 0..100")
    obj, _ = QualificationScore.objects.update_or_create(
        qualification_type=qualification_type,
        worker=worker,
        defaults={
            "score": score,
            "passed": score >= qualification_type.pass_mark,
            "taken_at": now or timezone.now(),
        },
    )
    return obj
