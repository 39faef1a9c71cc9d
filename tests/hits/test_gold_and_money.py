"""Gold HITs and spammers (seed 002 §II-C); the worker ledger: rewards and bonuses."""

from __future__ import annotations

from decimal import Decimal

import pytest
from django.db import IntegrityError, transaction

from hits.exceptions import HitRefused
from hits.kinds import KindValidationError
from hits.models import Assignment, GoldResult, LedgerEntry, WorkerBlock
from hits.selectors import campaigns_available_for, earnings_of
from hits.services import (
    BonusError,
    assignment_accept,
    assignment_approve,
    assignment_submit,
    worker_bonus,
)
from tests.hits.factories import AssignmentFactory, CampaignFactory, HITFactory
from tests.hits.kinds_for_tests import YESNO

pytestmark = pytest.mark.django_db
S = Assignment.Status
GOLD_YES = {"value": "yes", "comment": ""}


def do(hit, worker, value: str) -> Assignment:
    return assignment_submit(
        assignment=assignment_accept(hit=hit, worker=worker), answer={"value": value}
    )


def test_gold_answers_are_scored_per_worker(worker):
    campaign = CampaignFactory()
    gold = HITFactory(campaign=campaign, is_gold=True, gold_answer=GOLD_YES)
    plain = HITFactory(campaign=campaign)
    right = do(gold, worker, "yes")
    do(plain, worker, "no")
    assert list(GoldResult.objects.values_list("assignment", "correct")) == [(right.pk, True)]


def test_kind_gold_match_is_used_when_defined(worker, monkeypatch):
    monkeypatch.setattr(YESNO, "gold_match", lambda answer, gold: True, raising=False)
    gold = HITFactory(is_gold=True, gold_answer=GOLD_YES)
    do(gold, worker, "no")
    assert GoldResult.objects.get().correct is True


def test_repeated_wrong_gold_declares_a_spammer(worker):
    """Wilson rule with the defaults (upper bound < 0.4, K >= 3): 0 right of 5 is not
    enough evidence (upper 0.43), 0 of 6 is (upper 0.39)."""
    campaign = CampaignFactory(spam_min_gold=3)
    sibling = CampaignFactory(owner_user=campaign.owner_user)  # same requester
    elsewhere = CampaignFactory()  # another requester
    golds = [HITFactory(campaign=campaign, is_gold=True, gold_answer=GOLD_YES) for _ in range(6)]
    earlier = do(HITFactory(campaign=sibling), worker, "yes")
    kept = do(HITFactory(campaign=elsewhere), worker, "yes")
    for gold in golds[:5]:
        do(gold, worker, "no")
    assert not WorkerBlock.objects.exists()  # 0 of 5: not sure enough yet
    do(golds[5], worker, "no")  # 0 of 6
    block = WorkerBlock.objects.get()
    assert (block.worker, block.requester_user) == (worker, campaign.owner_user)
    statuses = dict(Assignment.objects.values_list("pk", "status"))
    assert statuses[earlier.pk] == S.REJECTED and statuses[kept.pk] == S.SUBMITTED
    assert all(s == S.REJECTED for pk, s in statuses.items() if pk != kept.pk)
    # blocked: the requester's campaigns disappear and accepting is refused
    HITFactory(campaign=sibling)
    HITFactory(campaign=elsewhere)
    assert {o.campaign for o in campaigns_available_for(worker=worker)} == {elsewhere}
    with pytest.raises(HitRefused) as exc:
        assignment_accept(hit=HITFactory(campaign=sibling), worker=worker)
    assert exc.value.code == "blocked"


def test_wrong_gold_for_another_requester_does_not_count(worker):
    """The gold record is per requester: mistakes made elsewhere block nobody here."""
    elsewhere = CampaignFactory()
    campaign = CampaignFactory()
    for c in (elsewhere, campaign):
        for _ in range(5):
            do(HITFactory(campaign=c, is_gold=True, gold_answer=GOLD_YES), worker, "no")
    # 0 right of 5 per requester is not enough; 0 of 10 together would be
    assert not WorkerBlock.objects.exists()
    assert not Assignment.objects.filter(status=S.REJECTED).exists()


def test_blank_work_is_refused(worker, monkeypatch):
    monkeypatch.setattr(YESNO, "validate_answer", lambda a, p, c: {"value": "", "comment": ""})
    a = assignment_accept(hit=HITFactory(), worker=worker)
    with pytest.raises(KindValidationError) as exc:
        assignment_submit(assignment=a, answer={})
    assert "empty" in exc.value.errors["answer"]


def submitted(worker) -> Assignment:
    return assignment_submit(assignment=AssignmentFactory(worker=worker), answer={"value": "yes"})


def test_approval_writes_one_reward_entry(worker):
    a = submitted(worker)
    assignment_approve(assignment=a)
    entry = LedgerEntry.objects.get()
    assert (entry.worker, entry.kind, entry.amount, entry.campaign) == (
        worker,
        "reward",
        Decimal("0.10"),
        a.hit.campaign,
    )
    with pytest.raises(IntegrityError), transaction.atomic():  # the database says: once
        LedgerEntry.objects.create(
            worker=worker, amount=1, kind="reward", assignment=a, campaign=a.hit.campaign
        )


def test_bonuses_add_up_and_bad_bonuses_are_refused(worker):
    a = submitted(worker)
    assignment_approve(assignment=a)
    worker_bonus(assignment=a, amount=Decimal("0.5"), reason="careful work")
    worker_bonus(assignment=a, amount=Decimal("0.25"), reason="again")
    earnings = earnings_of(worker=worker)
    assert (earnings.rewards, earnings.bonuses, earnings.total) == (
        Decimal("0.10"),
        Decimal("0.75"),
        Decimal("0.85"),
    )
    for amount, reason in ((Decimal("0"), "x"), (Decimal("-1"), "x"), (Decimal("5"), " ")):
        with pytest.raises(BonusError):
            worker_bonus(assignment=a, amount=amount, reason=reason)
    with pytest.raises(BonusError):  # nothing submitted yet
        worker_bonus(assignment=AssignmentFactory(worker=worker), amount=1, reason="early")
    assert LedgerEntry.objects.filter(kind="bonus").count() == 2
