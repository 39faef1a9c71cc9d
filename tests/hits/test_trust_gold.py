"""Gold that works: tolerant rate gold, the Wilson spam rule, a spammer's work reversed in
the ledger, platform-wide blocks, immediate feedback on gold in a training phase."""

from __future__ import annotations

import json
import random
from decimal import Decimal

import pytest
from django.contrib.messages import get_messages
from django.test import Client
from django.utils import timezone

from crowdplatform.quality.wilson import wilson_interval
from hits.exceptions import HitRefused
from hits.models import Assignment, GoldResult, LedgerEntry, WorkerBlock
from hits.selectors import campaigns_available_for, earnings_of
from hits.services import (
    assignment_accept,
    assignment_approve,
    assignment_submit,
    worker_bonus,
    worker_declare_spammer,
)
from tests.factories import UserFactory
from tests.hits.factories import CampaignFactory, HITFactory
from tests.hits.factories_kinds import cells_with

pytestmark = pytest.mark.django_db
S = Assignment.Status
GOLD_YES = {"value": "yes", "comment": ""}
MODEL_IDS = [f"m{i}" for i in range(10)]


def do(hit, worker, answer) -> Assignment:
    return assignment_submit(assignment=assignment_accept(hit=hit, worker=worker), answer=answer)


def yes_no(hit, worker, value: str) -> Assignment:
    return do(hit, worker, {"value": value})


# --------------------------------------------------------------------------- rate gold


def rate_payload() -> dict:
    return {
        "class_name": "house",
        "models": [{"id": m, "grid": cells_with(red=[i])} for i, m in enumerate(MODEL_IDS)],
    }


def rate_campaign(**fields):
    return CampaignFactory(kind="rate", config=fields.pop("config", {}), **fields)


def rate_gold(campaign, ratings: list[int]):
    return HITFactory(
        campaign=campaign,
        payload=rate_payload(),
        is_gold=True,
        gold_answer={"ratings": dict(zip(MODEL_IDS, ratings, strict=True))},
    )


def rated(ratings: list[int]) -> dict:
    return {"ratings": dict(zip(MODEL_IDS, ratings, strict=True))}


GOLD_RATINGS = [1, 2, 3, 4, 5, 5, 4, 3, 2, 1]


def off(one: list[int] = (), two: list[int] = ()) -> list[int]:
    """GOLD_RATINGS with the ratings at ``one`` one step off and those at ``two`` two
    steps off (inside 1..5)."""
    out = list(GOLD_RATINGS)
    for i in one:
        out[i] += 1 if out[i] < 5 else -1
    for i in two:
        out[i] += 2 if out[i] <= 3 else -2
    return out


@pytest.mark.parametrize(
    ("answer", "passes"),
    [
        (off(), True),
        (off(one=range(10)), True),  # all ten one step off
        (off(one=[0, 1], two=[8, 9]), True),  # 8 of 10 within one step
        (off(two=[2, 6, 9]), False),  # 7 of 10
    ],
)
def test_rate_gold_is_passed_within_one_step_on_eight_of_ten(worker, answer, passes):
    gold = rate_gold(rate_campaign(), GOLD_RATINGS)
    do(gold, worker, rated(answer))
    assert GoldResult.objects.get().correct is passes


def test_the_rate_gold_rule_is_configurable(worker, stranger):
    strict = rate_campaign(config={"gold_tolerance": 0, "gold_min_share": 1})
    loose = rate_campaign(config={"gold_tolerance": 2, "gold_min_share": 0.5})
    default = rate_campaign()
    do(rate_gold(strict, GOLD_RATINGS), worker, rated(off(one=[4])))
    far = off(two=[1, 2, 3, 5, 6, 7, 8, 9])  # none within one step, 8 within two
    far[0], far[4] = 5, 1  # four steps off
    do(rate_gold(loose, GOLD_RATINGS), stranger, rated(far))
    do(rate_gold(default, GOLD_RATINGS), stranger, rated(far))
    results = {r.campaign_id: r.correct for r in GoldResult.objects.all()}
    assert results == {strict.pk: False, loose.pk: True, default.pk: False}


def test_an_honest_rater_is_never_blocked_and_a_random_clicker_is(worker, stranger):
    """Seed 000's raters: an honest one agrees with the gold rating 70 % of the time and is
    one step off otherwise -- an exact comparison failed them on almost every gold HIT."""
    rng = random.Random(5)
    campaign = rate_campaign()
    golds = [rate_gold(campaign, [rng.randint(1, 5) for _ in MODEL_IDS]) for _ in range(20)]
    for gold in golds:
        truth = [gold.gold_answer["ratings"][m] for m in MODEL_IDS]
        honest = [
            t if rng.random() < 0.7 else min(5, max(1, t + rng.choice((-1, 1)))) for t in truth
        ]
        do(gold, worker, rated(honest))
    assert GoldResult.objects.filter(worker=worker, correct=False).count() == 0
    assert not WorkerBlock.objects.filter(worker=worker).exists()
    for gold in golds:
        if WorkerBlock.objects.filter(worker=stranger).exists():
            break
        do(gold, stranger, rated([rng.randint(1, 5) for _ in MODEL_IDS]))
    assert WorkerBlock.objects.filter(worker=stranger).exists()


# --------------------------------------------------------------------------- Wilson rule


def gold_answers(campaign, worker, pattern: str) -> None:
    """Answer one new gold HIT per letter: r = right, w = wrong."""
    for letter in pattern:
        gold = HITFactory(campaign=campaign, is_gold=True, gold_answer=GOLD_YES)
        yes_no(gold, worker, "yes" if letter == "r" else "no")


def blocked(worker) -> bool:
    return WorkerBlock.objects.filter(worker=worker).exists()


def test_a_worker_is_a_spammer_only_when_the_wilson_upper_bound_is_below_the_limit(worker):
    campaign = CampaignFactory(spam_min_gold=3, spam_max_upper=Decimal("0.4"))
    gold_answers(campaign, worker, "wwwww")
    assert wilson_interval(0, 5)[1] >= 0.4 and not blocked(worker)
    gold_answers(campaign, worker, "w")
    assert wilson_interval(0, 6)[1] < 0.4 and blocked(worker)


def test_sloppy_but_honest_workers_are_not_blocked_by_a_raw_error_rate(worker):
    """2 right of 5 is a 60 % error rate (the old rule blocked above 50 %); the data
    still allow a good accuracy, so the worker keeps working."""
    campaign = CampaignFactory(spam_min_gold=3)
    gold_answers(campaign, worker, "rwwrw")
    assert not blocked(worker)
    assert not Assignment.objects.filter(worker=worker, status=S.REJECTED).exists()


def test_the_limit_and_the_minimum_of_gold_are_the_campaigns(worker, stranger):
    eager = CampaignFactory(spam_min_gold=3, spam_max_upper=Decimal("0.7"))
    gold_answers(eager, worker, "ww")
    assert wilson_interval(0, 2)[1] < 0.7 and not blocked(worker)  # fewer than K = 3
    gold_answers(eager, worker, "w")
    assert blocked(worker)
    patient = CampaignFactory(spam_min_gold=8, spam_max_upper=Decimal("0.6"))
    gold_answers(patient, stranger, "wwwwwww")
    assert not blocked(stranger)  # upper bound well below 0.6 but only 7 gold answers
    gold_answers(patient, stranger, "w")
    assert blocked(stranger)


# --------------------------------------------------------------------------- reversal


def test_a_spammers_approved_unpaid_work_is_reversed_in_the_ledger_never_deleted(worker):
    campaign = CampaignFactory(spam_min_gold=3, reward=Decimal("0.10"))
    sibling = CampaignFactory(owner_user=campaign.owner_user, reward=Decimal("0.30"))
    elsewhere = CampaignFactory(reward=Decimal("0.50"))
    approved = yes_no(HITFactory(campaign=campaign), worker, "yes")
    assignment_approve(assignment=approved)
    worker_bonus(assignment=approved, amount=Decimal("0.25"), reason="good")
    approved_sibling = yes_no(HITFactory(campaign=sibling), worker, "yes")
    assignment_approve(assignment=approved_sibling)
    paid = yes_no(HITFactory(campaign=campaign), worker, "yes")
    assignment_approve(assignment=paid)
    LedgerEntry.objects.filter(assignment=paid).update(paid_at=timezone.now())
    pending = yes_no(HITFactory(campaign=campaign), worker, "yes")
    other = yes_no(HITFactory(campaign=elsewhere), worker, "yes")
    assignment_approve(assignment=other)
    before = list(LedgerEntry.objects.order_by("pk").values_list("pk", "kind", "amount"))
    assert earnings_of(worker=worker).total == Decimal("1.25")

    gold_answers(campaign, worker, "wwwwww")  # 0 right of 6: declared a spammer

    statuses = dict(Assignment.objects.values_list("pk", "status"))
    assert statuses[approved.pk] == statuses[approved_sibling.pk] == S.REJECTED
    assert statuses[pending.pk] == S.REJECTED
    assert statuses[paid.pk] == S.APPROVED  # the money is gone: the work stays approved
    assert statuses[other.pk] == S.APPROVED  # another requester's
    # every earlier entry is still there, unchanged
    assert (
        list(
            LedgerEntry.objects.filter(pk__in=[pk for pk, _, _ in before])
            .order_by("pk")
            .values_list("pk", "kind", "amount")
        )
        == before
    )
    reversals = LedgerEntry.objects.filter(kind=LedgerEntry.Kind.REVERSAL)
    assert sorted((r.assignment_id, r.reverses.kind, r.amount) for r in reversals) == sorted(
        [
            (approved.pk, "reward", Decimal("-0.10")),
            (approved.pk, "bonus", Decimal("-0.25")),
            (approved_sibling.pk, "reward", Decimal("-0.30")),
        ]
    )
    assert all(r.amount == -r.reverses.amount for r in reversals)
    earnings = earnings_of(worker=worker)
    assert earnings.reversals == Decimal("-0.65")
    assert earnings.total == Decimal("0.10") + Decimal("0.50")  # the paid one and elsewhere
    # declaring again reverses nothing twice
    outcome = worker_declare_spammer(campaign=campaign, worker=worker, reason="again")
    assert outcome.reversal_entries == 0 and reversals.count() == 3


def test_the_workers_page_shows_what_was_taken_back(worker):
    campaign = CampaignFactory(spam_min_gold=3)
    assignment_approve(assignment=yes_no(HITFactory(campaign=campaign), worker, "yes"))
    worker_declare_spammer(campaign=campaign, worker=worker, reason="test")
    client = Client()
    client.force_login(worker)
    page = client.get("/hits/mine/").content.decode()
    assert 'id="earnings-reversals">$-0.10<' in page
    assert 'id="earnings-total">$0.00<' in page


# --------------------------------------------------------------------------- platform block


def admin_client(user) -> Client:
    client = Client()
    client.force_login(user)
    return client


def test_a_platform_admin_blocks_a_worker_for_every_requester(worker, requester, other_requester):
    mine = CampaignFactory(owner_user=requester)
    theirs = CampaignFactory(owner_user=other_requester)
    HITFactory(campaign=theirs)
    assignment = yes_no(HITFactory(campaign=mine), worker, "yes")
    root = UserFactory(username="root", is_staff=True, is_superuser=True)
    response = admin_client(root).post(
        "/admin/hits/assignment/",
        {
            "action": "block_workers_platform",
            "_selected_action": [assignment.pk],
            "apply": "1",
            "reason": "bot ring",
        },
    )
    assert response.status_code == 302
    block = WorkerBlock.objects.get(worker=worker)
    assert block.requester_user is None and block.requester_client is None
    assert campaigns_available_for(worker=worker) == []
    with pytest.raises(HitRefused) as exc:
        assignment_accept(hit=HITFactory(campaign=theirs), worker=worker)
    assert exc.value.code == "blocked"
    page = admin_client(root).get("/admin/hits/workerblock/").content.decode()
    assert "the whole platform" in page
    # a requester sees neither the action nor the platform's block
    desk = admin_client(requester)
    listing = desk.get("/admin/hits/assignment/").content.decode()
    assert "block_workers_platform" not in listing
    assert "the whole platform" not in desk.get("/admin/hits/workerblock/").content.decode()


def test_a_requester_cannot_block_platform_wide(worker, requester):
    assignment = yes_no(HITFactory(campaign=CampaignFactory(owner_user=requester)), worker, "yes")
    admin_client(requester).post(
        "/admin/hits/assignment/",
        {
            "action": "block_workers_platform",
            "_selected_action": [assignment.pk],
            "apply": "1",
            "reason": "x",
        },
    )
    assert not WorkerBlock.objects.exists()


# --------------------------------------------------------------------------- feedback


def submit_page(client: Client, hit) -> tuple:
    accepted = client.post(f"/hits/{hit.pk}/accept/")
    assignment_url = accepted["Location"]
    done = client.post(assignment_url + "submit/", {"answer": json.dumps({"value": "no"})})
    return done, [str(m) for m in get_messages(done.wsgi_request)]


def test_in_a_training_phase_the_worker_sees_right_away_how_they_did_on_gold(worker):
    client = admin_client(worker)
    training = CampaignFactory(gold_feedback=True)
    gold = HITFactory(campaign=training, is_gold=True, gold_answer=GOLD_YES)
    done, messages = submit_page(client, gold)
    assignment = Assignment.objects.get(hit=gold, worker=worker)
    assert done["Location"] == f"/hits/assignments/{assignment.pk}/"
    assert any("control item" in m and "wrong" in m for m in messages)
    page = client.get(done["Location"]).content.decode()
    assert 'id="hit-gold-feedback"' in page and "Not quite" in page
    expected = page.split('id="hit-gold-expected">', 1)[1].split("</div>", 1)[0]
    assert '<strong class="yesno-answer">yes</strong>' in expected


def test_outside_training_gold_is_not_revealed(worker):
    client = admin_client(worker)
    campaign = CampaignFactory(gold_feedback=False)
    gold = HITFactory(campaign=campaign, is_gold=True, gold_answer=GOLD_YES)
    done, messages = submit_page(client, gold)
    assert done["Location"] == "/hits/"
    assert not any("control item" in m for m in messages)
    assignment = Assignment.objects.get(hit=gold, worker=worker)
    page = client.get(f"/hits/assignments/{assignment.pk}/").content.decode()
    assert "hit-gold-feedback" not in page
    # a plain HIT of a training campaign gets no feedback either
    training = CampaignFactory(gold_feedback=True)
    done, messages = submit_page(client, HITFactory(campaign=training))
    assert done["Location"] == "/hits/" and not any("control item" in m for m in messages)
