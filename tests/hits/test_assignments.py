"""The assignment state machine: accept, submit, approve/reject, return, expire."""

from __future__ import annotations

import threading
from datetime import timedelta

import pytest
from django.db import close_old_connections, connection
from django.utils import timezone

from hits.exceptions import HitRefused
from hits.kinds import KindValidationError
from hits.models import Assignment, Campaign, LedgerEntry
from hits.selectors import campaigns_available_for, hit_next_for
from hits.services import (
    assignment_accept,
    assignment_approve,
    assignment_reject,
    assignment_return,
    assignment_submit,
    assignments_expire_overdue,
)
from tests.factories import UserFactory
from tests.hits.factories import CampaignFactory, HITFactory

pytestmark = pytest.mark.django_db
S = Assignment.Status


def test_accept_submit_approve_pays_the_reward(worker):
    hit = HITFactory()
    a = assignment_accept(hit=hit, worker=worker)
    assert a.status == S.ACCEPTED
    assert a.deadline - a.accepted_at == hit.campaign.assignment_duration
    a = assignment_submit(assignment=a, answer={"value": "yes"})
    assert a.status == S.SUBMITTED and a.answer == {"value": "yes", "comment": ""}
    assert a.auto_approve_at == a.submitted_at + hit.campaign.auto_approval_delay
    assert assignment_approve(assignment=a, feedback="thanks")
    a.refresh_from_db()
    assert a.status == S.APPROVED and a.reviewed_at is not None
    entry = LedgerEntry.objects.get(assignment=a)
    assert (entry.kind, entry.amount, entry.worker) == ("reward", hit.campaign.reward, worker)
    # a second approval changes nothing and pays nothing
    assert not assignment_approve(assignment=a)
    assert LedgerEntry.objects.filter(assignment=a).count() == 1


def test_reject_keeps_reason_and_pays_nothing(worker):
    a = assignment_accept(hit=HITFactory(), worker=worker)
    assignment_submit(assignment=a, answer={"value": "no"})
    assert assignment_reject(assignment=a, feedback="wrong question read")
    a.refresh_from_db()
    assert (a.status, a.feedback) == (S.REJECTED, "wrong question read")
    assert not LedgerEntry.objects.exists()
    # rejected work cannot be auto-approved later; only an explicit overturn approves it
    assert not assignment_approve(assignment=a)
    assert assignment_approve(assignment=a, allow_rejected=True)
    assert LedgerEntry.objects.filter(assignment=a, kind="reward").count() == 1


def test_bad_answer_is_refused_and_assignment_stays_accepted(worker):
    a = assignment_accept(hit=HITFactory(), worker=worker)
    with pytest.raises(KindValidationError) as exc:
        assignment_submit(assignment=a, answer={"value": "maybe"})
    assert "value" in exc.value.errors
    a.refresh_from_db()
    assert a.status == S.ACCEPTED and a.answer is None


def test_cannot_submit_twice_or_after_return(worker):
    a = assignment_accept(hit=HITFactory(), worker=worker)
    assignment_submit(assignment=a, answer={"value": "no"})
    with pytest.raises(HitRefused) as exc:
        assignment_submit(assignment=a, answer={"value": "yes"})
    assert exc.value.code == "not_active"
    b = assignment_accept(hit=HITFactory(), worker=worker)
    assert assignment_return(assignment=b)
    assert not assignment_return(assignment=b)
    with pytest.raises(HitRefused):
        assignment_submit(assignment=b, answer={"value": "yes"})


def test_return_gives_the_slot_back(worker):
    hit = HITFactory(campaign=CampaignFactory(assignments_per_hit=1))
    a = assignment_accept(hit=hit, worker=worker)
    other = UserFactory()
    with pytest.raises(HitRefused) as exc:
        assignment_accept(hit=hit, worker=other)
    assert exc.value.code == "full"
    assignment_return(assignment=a)
    assert assignment_accept(hit=hit, worker=other).status == S.ACCEPTED


def test_expiry_frees_the_slot_and_late_submit_is_refused(worker):
    hit = HITFactory(campaign=CampaignFactory(assignments_per_hit=1))
    a = assignment_accept(hit=hit, worker=worker)
    later = a.deadline + timedelta(seconds=1)
    with pytest.raises(HitRefused) as exc:
        assignment_submit(assignment=a, answer={"value": "yes"}, now=later)
    assert exc.value.code == "expired"
    a.refresh_from_db()
    assert a.status == S.EXPIRED
    assert assignment_accept(hit=hit, worker=UserFactory(), now=later).status == S.ACCEPTED


def test_expire_overdue_only_touches_overdue_accepted(worker):
    campaign = CampaignFactory()
    overdue = assignment_accept(hit=HITFactory(campaign=campaign), worker=worker)
    fresh = assignment_accept(hit=HITFactory(campaign=campaign), worker=worker)
    done = assignment_accept(hit=HITFactory(campaign=campaign), worker=worker)
    assignment_submit(assignment=done, answer={"value": "yes"})
    Assignment.objects.filter(pk__in=[overdue.pk, done.pk]).update(
        deadline=timezone.now() - timedelta(minutes=1)
    )
    assert assignments_expire_overdue() == 1
    assert assignments_expire_overdue() == 0
    statuses = dict(Assignment.objects.values_list("pk", "status"))
    assert statuses == {overdue.pk: S.EXPIRED, fresh.pk: S.ACCEPTED, done.pk: S.SUBMITTED}


def test_no_double_work_even_after_return(worker):
    hit = HITFactory()
    a = assignment_accept(hit=hit, worker=worker)
    with pytest.raises(HitRefused) as exc:
        assignment_accept(hit=hit, worker=worker)
    assert exc.value.code == "already_done"
    assignment_return(assignment=a)
    with pytest.raises(HitRefused) as exc:
        assignment_accept(hit=hit, worker=worker)
    assert exc.value.code == "already_done"
    assert hit_next_for(worker=worker, campaign=hit.campaign) is None


def test_never_more_assignments_than_asked(worker):
    hit = HITFactory(campaign=CampaignFactory(assignments_per_hit=2))
    assignment_accept(hit=hit, worker=worker)
    second = assignment_accept(hit=hit, worker=UserFactory())
    assignment_submit(assignment=second, answer={"value": "no"})
    assignment_reject(assignment=second, feedback="careless")
    with pytest.raises(HitRefused) as exc:
        assignment_accept(hit=hit, worker=UserFactory())
    assert exc.value.code == "full"  # a rejected assignment keeps its slot by default


def test_republish_rejected_gives_a_rejected_slot_back(worker):
    hit = HITFactory(campaign=CampaignFactory(assignments_per_hit=1, republish_rejected=True))
    a = assignment_accept(hit=hit, worker=worker)
    assignment_submit(assignment=a, answer={"value": "no"})
    assignment_reject(assignment=a, feedback="careless")
    assert assignment_accept(hit=hit, worker=UserFactory()).status == S.ACCEPTED


def test_gold_hits_take_every_worker_once(worker):
    campaign = CampaignFactory(assignments_per_hit=1)
    gold = HITFactory(campaign=campaign, is_gold=True, gold_answer={"value": "yes", "comment": ""})
    for _ in range(3):
        assignment_accept(hit=gold, worker=UserFactory())
    assert assignment_accept(hit=gold, worker=worker).status == S.ACCEPTED


@pytest.mark.parametrize(
    ("status", "code"),
    [("paused", "paused"), ("draft", "closed"), ("finished", "closed")],
)
def test_closed_campaigns_refuse_accepts(worker, status, code):
    hit = HITFactory(campaign=CampaignFactory(status=status))
    with pytest.raises(HitRefused) as exc:
        assignment_accept(hit=hit, worker=worker)
    assert exc.value.code == code
    assert campaigns_available_for(worker=worker) == []


def test_campaign_past_its_lifetime_refuses(worker):
    hit = HITFactory(campaign=CampaignFactory(expires_at=timezone.now() - timedelta(seconds=1)))
    with pytest.raises(HitRefused) as exc:
        assignment_accept(hit=hit, worker=worker)
    assert exc.value.code == "expired"


def test_available_list_counts_free_hits_per_campaign(worker):
    campaign = CampaignFactory(assignments_per_hit=1)
    hits = [HITFactory(campaign=campaign) for _ in range(3)]
    assignment_accept(hit=hits[0], worker=UserFactory())  # full now
    assignment_accept(hit=hits[1], worker=worker)  # mine
    offers = campaigns_available_for(worker=worker)
    assert [(o.campaign, o.available) for o in offers] == [(campaign, 1)]
    assert hit_next_for(worker=worker, campaign=campaign) == hits[2]


@pytest.mark.django_db(transaction=True)
def test_concurrent_accepts_never_over_assign():
    if connection.vendor != "postgresql":
        pytest.skip("needs PostgreSQL: SQLite has no row locks (run with DATABASE_URL)")
    n_workers, per_hit = 12, 3
    hit = HITFactory(campaign=CampaignFactory(assignments_per_hit=per_hit))
    workers = [UserFactory(username=f"racer{i}") for i in range(n_workers)]
    barrier = threading.Barrier(n_workers)
    outcomes: list[str] = []
    lock = threading.Lock()

    def race(worker):
        try:
            barrier.wait()
            try:
                assignment_accept(hit=hit, worker=worker)
                result = "accepted"
            except HitRefused as exc:
                result = exc.code
            with lock:
                outcomes.append(result)
        finally:
            close_old_connections()
            connection.close()

    threads = [threading.Thread(target=race, args=(w,)) for w in workers]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(outcomes) == sorted(["accepted"] * per_hit + ["full"] * (n_workers - per_hit))
    assert Assignment.objects.filter(hit=hit).count() == per_hit
    assert Campaign.objects.get(pk=hit.campaign_id).status == "published"


def test_an_overdue_assignment_frees_its_slot_at_accept_time(worker):
    hit = HITFactory(campaign=CampaignFactory(assignments_per_hit=1))
    late = assignment_accept(hit=hit, worker=worker)
    after_deadline = late.deadline + timedelta(seconds=1)
    taken = assignment_accept(hit=hit, worker=UserFactory(), now=after_deadline)
    assert taken.status == S.ACCEPTED
    late.refresh_from_db()
    assert late.status == S.EXPIRED
