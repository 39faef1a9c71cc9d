"""Gold mixed into each worker's sequence: one among the first five HITs of a campaign,
then about ``gold_share``, in random positions; returning a gold HIT does not skip it."""

from __future__ import annotations

from collections import Counter
from decimal import Decimal

import numpy as np
import pytest

from hits.selectors import FIRST_GOLD_WITHIN, gold_schedule, gold_seed, hit_next_for
from hits.services import assignment_accept, assignment_return
from tests.factories import UserFactory
from tests.hits.factories import CampaignFactory, HITFactory

pytestmark = pytest.mark.django_db
GOLD = {"value": "yes", "comment": ""}


def campaign_with(plain: int, gold: int, **fields):
    campaign = CampaignFactory(assignments_per_hit=50, **fields)
    HITFactory.create_batch(plain, campaign=campaign)
    for _ in range(gold):
        HITFactory(campaign=campaign, is_gold=True, gold_answer=GOLD)
    return campaign


def sequence(campaign, worker, n: int) -> list[bool]:
    """The worker takes the next HIT n times; True where it was gold."""
    out = []
    for _ in range(n):
        hit = hit_next_for(worker=worker, campaign=campaign)
        assert hit is not None
        assignment_accept(hit=hit, worker=worker)
        out.append(hit.is_gold)
    return out


def test_every_worker_meets_gold_among_their_first_five_hits():
    """Gold HITs are uploaded last (highest ids) and are a small share: served in id
    order, nobody would see one in their first five."""
    campaign = campaign_with(plain=30, gold=4, gold_share=Decimal("0"))
    firsts = []
    for _ in range(15):
        seq = sequence(campaign, UserFactory(password=None), FIRST_GOLD_WITHIN)
        assert any(seq), seq
        firsts.append(seq.index(True))
    # in random positions: not always the same place in the first five
    assert len(set(firsts)) >= 3


def test_after_the_first_five_the_workers_follow_their_own_random_schedule():
    """With gold to spare, the HITs served are gold exactly where the worker's schedule
    says (about gold_share of them, different places for different workers)."""
    campaign = campaign_with(plain=80, gold=40, gold_share=Decimal("0.1"))
    served = []
    for _ in range(2):
        worker = UserFactory(password=None)
        seq = sequence(campaign, worker, 40)
        expected = gold_schedule(40, share=0.1, seed=gold_seed(campaign.pk, worker.pk))
        assert seq == expected.tolist()
        served.append(seq)
    assert served[0] != served[1]
    later = served[0][FIRST_GOLD_WITHIN:] + served[1][FIRST_GOLD_WITHIN:]
    assert 0 < sum(later) < 0.3 * len(later)


def test_the_schedule_share_and_positions_over_many_workers():
    n, workers, share = 105, 3000, 0.1
    schedules = np.array([gold_schedule(n, share=share, seed=s) for s in range(workers)])
    assert schedules[:, :FIRST_GOLD_WITHIN].any(axis=1).all()
    rest = schedules[:, FIRST_GOLD_WITHIN:].mean()
    sd = (share * (1 - share) / (workers * (n - FIRST_GOLD_WITHIN))) ** 0.5
    assert abs(rest - share) < 5 * sd
    # each later position is gold for about `share` of the workers (no fixed slots)
    per_position = schedules[:, FIRST_GOLD_WITHIN:].mean(axis=0)
    assert per_position.min() > share - 5 * (share * (1 - share) / workers) ** 0.5
    # the first gold is anywhere in the first five, about evenly
    first = Counter(int(np.argmax(row)) for row in schedules)
    assert set(first) == set(range(FIRST_GOLD_WITHIN))
    assert min(first.values()) > 0.12 * workers
    # a longer schedule extends a shorter one: past positions never change
    assert np.array_equal(
        gold_schedule(20, share=share, seed=7), gold_schedule(50, share=share, seed=7)[:20]
    )


def test_returning_a_gold_hit_does_not_skip_it():
    campaign = campaign_with(plain=20, gold=6, gold_share=Decimal("0"))
    worker = UserFactory(password=None)
    seen_gold = None
    for _ in range(FIRST_GOLD_WITHIN):
        hit = hit_next_for(worker=worker, campaign=campaign)
        if hit.is_gold:
            seen_gold = hit
            break
        assignment_accept(hit=hit, worker=worker)
    assert seen_gold is not None
    assignment_return(assignment=assignment_accept(hit=seen_gold, worker=worker))
    again = hit_next_for(worker=worker, campaign=campaign)
    assert again.is_gold and again.pk != seen_gold.pk


def test_workers_meet_the_gold_hits_in_different_orders():
    campaign = campaign_with(plain=5, gold=12, gold_share=Decimal("0"))
    first_golds = set()
    for _ in range(8):
        worker = UserFactory(password=None)
        hit = _take(campaign, worker)
        while not hit.is_gold:  # the first gold HIT this worker is given
            hit = _take(campaign, worker)
        first_golds.add(hit.pk)
    assert len(first_golds) >= 3


def _take(campaign, worker):
    hit = hit_next_for(worker=worker, campaign=campaign)
    if hit is not None:
        assignment_accept(hit=hit, worker=worker)
    return hit


def test_without_gold_due_the_oldest_plain_hit_comes_first_and_gold_when_plain_ran_out():
    campaign = campaign_with(plain=3, gold=2, gold_share=Decimal("0"))
    worker = UserFactory(password=None)
    seq = [_take(campaign, worker) for _ in range(5)]
    plain = [h.pk for h in seq if not h.is_gold]
    assert plain == sorted(plain) and len(plain) == 3
    assert sum(h.is_gold for h in seq) == 2  # the first-five gold, then the other one
    assert _take(campaign, worker) is None
