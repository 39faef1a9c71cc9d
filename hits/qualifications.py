"""Qualification requirements: who may see and accept a campaign's HITs.

Two sources of qualification values (seed 002 §II, §II-C):

* **system** values computed from the worker's record: ``approval_rate`` (percent of the
  worker's reviewed assignments that were approved; 100 with nothing reviewed yet, as on
  Mechanical Turk) and ``approved_count`` (approved assignments);
* **requester-defined tests** (:class:`~hits.models.QualificationType`): the worker's
  latest score in percent. Only a *passed* score (``score >= pass_mark``) counts as having
  the qualification; a failed attempt is kept only for the retake rule.

A requirement compares a value with ``>=``, ``<=``, ``=`` or asks that it ``exists``
(for a system value "exists" means the worker has any reviewed work).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from decimal import Decimal
from typing import Any

from django.db.models import Count, Q

from .models import (
    Assignment,
    Campaign,
    QualificationRequirement,
    QualificationScore,
)


@dataclass(frozen=True)
class WorkerRecord:
    """What requirements are checked against."""

    approved: int = 0
    rejected: int = 0
    submitted: int = 0
    scores: dict[int, int] = field(default_factory=dict)  # passed tests: type id -> score

    @property
    def reviewed(self) -> int:
        return self.approved + self.rejected

    @property
    def approval_rate(self) -> Decimal:
        """Approved share of reviewed work in percent (100 when nothing was reviewed)."""
        if self.reviewed == 0:
            return Decimal(100)
        return (Decimal(self.approved) * 100 / Decimal(self.reviewed)).quantize(Decimal("0.01"))


def worker_record(*, worker: Any) -> WorkerRecord:
    """The worker's approval statistics and passed qualification scores (two queries)."""
    if worker is None or not getattr(worker, "is_authenticated", False):
        return WorkerRecord()
    counts = Assignment.objects.filter(worker=worker).aggregate(
        approved=Count("id", filter=Q(status=Assignment.Status.APPROVED)),
        rejected=Count("id", filter=Q(status=Assignment.Status.REJECTED)),
        submitted=Count("id", filter=Q(status=Assignment.Status.SUBMITTED)),
    )
    scores = dict(
        QualificationScore.objects.filter(worker=worker, passed=True).values_list(
            "qualification_type_id", "score"
        )
    )
    return WorkerRecord(
        approved=counts["approved"] or 0,
        rejected=counts["rejected"] or 0,
        submitted=counts["submitted"] or 0,
        scores=scores,
    )


def _value_of(requirement: QualificationRequirement, record: WorkerRecord) -> Decimal | None:
    if requirement.system == QualificationRequirement.System.APPROVAL_RATE:
        return (
            record.approval_rate if requirement.comparator != "exists" or record.reviewed else None
        )
    if requirement.system == QualificationRequirement.System.APPROVED_COUNT:
        return (
            Decimal(record.approved)
            if requirement.comparator != "exists" or record.approved
            else None
        )
    score = record.scores.get(requirement.qualification_type_id or -1)
    return None if score is None else Decimal(score)


def compare(value: Decimal | None, comparator: str, target: Decimal | None) -> bool:
    """``value <comparator> target``; a missing value fails every comparator."""
    if value is None:
        return False
    if comparator == "exists":
        return True
    if target is None:
        return False
    if comparator == ">=":
        return value >= target
    if comparator == "<=":
        return value <= target
    if comparator == "=":
        return value == target
    raise ValueError(f"unknown comparator {comparator!r}")


def requirement_met(requirement: QualificationRequirement, record: WorkerRecord) -> bool:
    return compare(_value_of(requirement, record), requirement.comparator, requirement.value)


def format_number(value: Decimal | None) -> str:
    """``90.00`` -> ``90``, ``0.50`` -> ``0.5``."""
    if value is None:
        return ""
    return f"{value.normalize():f}"


def describe(requirement: QualificationRequirement) -> str:
    """A sentence for the worker: what they lack."""
    if requirement.system:
        subject = requirement.get_system_display()
    else:
        subject = f'the qualification "{requirement.qualification_type}"'
    if requirement.comparator == "exists":
        return f"{subject} is required"
    words = {">=": "at least", "<=": "at most", "=": "exactly"}[requirement.comparator]
    return f"{subject} must be {words} {format_number(requirement.value)}"


def unmet_requirements(
    *, campaign: Campaign, record: WorkerRecord
) -> list[QualificationRequirement]:
    """The campaign's requirements this record does not meet (uses a prefetch if present)."""
    return [r for r in campaign.requirements.all() if not requirement_met(r, record)]
