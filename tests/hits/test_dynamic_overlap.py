"""Dynamic overlap: a HIT whose answers are not confident gets one more assignment at a
time, up to the campaign's maximum, and no more once they are."""

from __future__ import annotations

from decimal import Decimal

import pytest

from hits.exceptions import HitRefused
from hits.models import HIT, Assignment
from hits.selectors import hits_open_for, progress_of
from hits.services import assignment_accept, assignment_submit
from tests.factories import UserFactory
from tests.hits.factories import CampaignFactory, HITFactory
from tests.hits.factories_kinds import cells_with
from tests.hits.kinds_for_tests import YESNO

pytestmark = pytest.mark.django_db
MODEL_IDS = [f"m{i}" for i in range(10)]


@pytest.fixture
def categorical(monkeypatch):
    """The yes/no test kind as a categorical kind (its answer's value is the label)."""
    monkeypatch.setattr(YESNO, "categorical_label", lambda a, p: a["value"], raising=False)
    monkeypatch.setattr(YESNO, "categories", lambda p, c: ["yes", "no"], raising=False)


def answer_until_full(hit, answers: list) -> list[str]:
    """New workers take and answer the HIT in turn until it takes nobody more (or the
    answers run out). Returns what was answered."""
    given = []
    for answer in answers:
        try:
            assignment = assignment_accept(hit=hit, worker=UserFactory(password=None))
        except HitRefused as exc:
            assert exc.code == "full"
            break
        assignment_submit(assignment=assignment, answer=answer)
        given.append(answer)
    return given


def slots(hit) -> int:
    hit = HIT.objects.select_related("campaign").get(pk=hit.pk)
    return hit.campaign.assignments_per_hit + hit.extra_assignments


def yes(v: str) -> dict:
    return {"value": v}


def test_an_agreed_categorical_hit_stops_as_soon_as_it_is_confident(categorical):
    """Workers without gold count at reliability 0.8: two agreeing answers give a
    posterior of 16/17 = 0.94 < 0.95, three give 64/65."""
    campaign = CampaignFactory(
        assignments_per_hit=2, max_assignments_per_hit=5, overlap_confidence=Decimal("0.95")
    )
    hit = HITFactory(campaign=campaign)
    given = answer_until_full(hit, [yes("yes")] * 6)
    assert len(given) == 3 and slots(hit) == 3


def test_a_contested_categorical_hit_grows_to_the_maximum_and_no_further(categorical):
    campaign = CampaignFactory(assignments_per_hit=2, max_assignments_per_hit=5)
    hit = HITFactory(campaign=campaign)
    given = answer_until_full(hit, [yes(v) for v in ["yes", "no"] * 5])
    assert len(given) == 5 and slots(hit) == 5


def test_a_slot_is_added_only_once_every_slot_is_answered(categorical):
    campaign = CampaignFactory(assignments_per_hit=2, max_assignments_per_hit=5)
    hit = HITFactory(campaign=campaign)
    first = assignment_accept(hit=hit, worker=UserFactory(password=None))
    second = assignment_accept(hit=hit, worker=UserFactory(password=None))
    assignment_submit(assignment=first, answer=yes("yes"))
    assert slots(hit) == 2  # the second worker is still at it
    worker = UserFactory(password=None)
    assert not hits_open_for(worker=worker).filter(pk=hit.pk).exists()
    assignment_submit(assignment=second, answer=yes("no"))
    assert slots(hit) == 3
    assert hits_open_for(worker=worker).filter(pk=hit.pk).exists()
    assert progress_of(campaign)["needed"] == 3


def test_campaigns_without_a_maximum_keep_their_overlap(categorical):
    campaign = CampaignFactory(assignments_per_hit=2)
    hit = HITFactory(campaign=campaign)
    assert len(answer_until_full(hit, [yes(v) for v in ["yes", "no"] * 3])) == 2


def test_a_gold_workers_answer_weighs_more(categorical):
    """A worker with a good gold record is more reliable: their agreement ends the HIT
    sooner than that of two unknown workers."""
    campaign = CampaignFactory(assignments_per_hit=2, max_assignments_per_hit=5)
    good = [UserFactory(password=None) for _ in range(2)]
    for worker in good:
        for _ in range(10):
            gold = HITFactory(
                campaign=campaign, is_gold=True, gold_answer={"value": "yes", "comment": ""}
            )
            assignment_submit(
                assignment=assignment_accept(hit=gold, worker=worker), answer=yes("yes")
            )
    hit = HITFactory(campaign=campaign)
    for worker in good:
        assignment_submit(assignment=assignment_accept(hit=hit, worker=worker), answer=yes("no"))
    assert slots(hit) == 2  # (14/15)^2 odds: confident with two answers


# --------------------------------------------------------------------------- ratings


def rate_hit(campaign):
    return HITFactory(
        campaign=campaign,
        payload={
            "class_name": "house",
            "models": [{"id": m, "grid": cells_with(red=[i])} for i, m in enumerate(MODEL_IDS)],
        },
    )


def ratings(values: list[int]) -> dict:
    return {"ratings": dict(zip(MODEL_IDS, values, strict=True))}


def test_ratings_get_more_answers_while_a_mean_ratings_interval_is_too_wide():
    """With the sd floored at half a step, three answers give an interval of 2.5 and two
    of 9: agreeing raters stop at three; raters far apart go on to the maximum."""
    campaign = CampaignFactory(
        kind="rate",
        config={},
        assignments_per_hit=2,
        max_assignments_per_hit=5,
        overlap_max_width=Decimal("3"),
    )
    agreed = rate_hit(campaign)
    assert len(answer_until_full(agreed, [ratings([3] * 10)] * 6)) == 3
    assert slots(agreed) == 3
    contested = rate_hit(campaign)
    far_apart = [ratings([1] * 10), ratings([5] * 10)] * 3
    assert len(answer_until_full(contested, far_apart)) == 5
    assert slots(contested) == 5


def test_rejected_answers_keep_their_slot_and_leave_the_evidence(categorical):
    campaign = CampaignFactory(assignments_per_hit=2, max_assignments_per_hit=4)
    hit = HITFactory(campaign=campaign)
    a = assignment_accept(hit=hit, worker=UserFactory(password=None))
    b = assignment_accept(hit=hit, worker=UserFactory(password=None))
    assignment_submit(assignment=a, answer=yes("yes"))
    Assignment.objects.filter(pk=a.pk).update(status=Assignment.Status.REJECTED)
    assignment_submit(assignment=b, answer=yes("yes"))
    assert slots(hit) == 3  # one counted answer is not confident
