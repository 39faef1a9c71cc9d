"""The worker ledger: rewards (written by ``assignment_approve``) and bonuses.

No real payments: the ledger is what the platform owes each worker.
"""

from __future__ import annotations

from decimal import Decimal

from django.db import transaction

from crowdplatform.core.errors import InvalidInput
from hits.models import Assignment, LedgerEntry

BONUSABLE = (Assignment.Status.SUBMITTED, Assignment.Status.APPROVED, Assignment.Status.REJECTED)
MAX_BONUS = Decimal("1000.00")


class BonusError(InvalidInput, ValueError):
    """A bonus that cannot be paid (amount or assignment state)."""


@transaction.atomic
def worker_bonus(*, assignment: Assignment, amount: Decimal, reason: str) -> LedgerEntry:
    """Pay a bonus for submitted work (any number of bonuses per assignment)."""
    amount = Decimal(amount).quantize(Decimal("0.01"))
    if amount <= 0:
        raise BonusError("the bonus must be more than 0")
    if amount > MAX_BONUS:
        raise BonusError(f"the bonus must be at most {MAX_BONUS}")
    if not reason.strip():
        raise BonusError("say why the worker gets the bonus")
    assignment = Assignment.objects.select_related("hit__campaign").get(pk=assignment.pk)
    if assignment.status not in BONUSABLE:
        raise BonusError(f"assignment {assignment.pk} is {assignment.status}: nothing to reward")
    return LedgerEntry.objects.create(
        worker_id=assignment.worker_id,
        amount=amount,
        kind=LedgerEntry.Kind.BONUS,
        assignment=assignment,
        campaign=assignment.hit.campaign,
        reason=reason.strip()[:500],
    )
