"""Supervisors (seed 002 §II-C): the adjudication queue lists disagreeing items, the
decision is final, recorded with who and why, overrides the aggregate in the results and
counts as gold for the workers involved; strangers are refused. Blank or trivial work is
rejected at once with a reason the worker sees, and counts against them."""

from __future__ import annotations

import io
import math
from datetime import timedelta
from decimal import Decimal

import pytest
from django.test import Client
from PIL import Image as PILImage
from rest_framework.test import APIClient

from crowdplatform.media.services import image_store
from hits.models import HIT, Adjudication, Assignment, GoldResult, WorkerBlock
from hits.selectors import adjudication_queue, is_supervisor
from hits.services import HitItem, assignment_accept, assignment_submit, campaign_create
from hits.services.grading import grading_campaign_create
from hits.services.supervision import (
    AdjudicationRefused,
    adjudication_decide,
    supervisor_grant,
)
from tests.factories import RobotClientFactory, UserFactory, robot_with_token
from tests.hits.factories import CampaignFactory, HITFactory
from tests.hits.kinds_for_tests import YESNO

pytestmark = pytest.mark.django_db
TERMS = {
    "reward": Decimal("0.10"),
    "assignment_duration": timedelta(minutes=10),
    "lifetime": timedelta(days=7),
    "auto_approval_delay": timedelta(days=3),
}
ITEMS = [{"id": f"m{i}", "kind": "image", "url": f"/media/m{i}.png"} for i in range(4)]


def grade_campaign(*, owner_user=None, owner_client=None, **fields):
    return grading_campaign_create(
        owner_user=owner_user,
        owner_client=owner_client,
        items=ITEMS,
        repeats=1,
        seed=0,
        assignments_per_hit=3,
        publish=True,
        **fields,
    )


def submit(hit, worker, answer) -> Assignment:
    return assignment_submit(assignment=assignment_accept(hit=hit, worker=worker), answer=answer)


GOOD = {"grades": {"m0": 9, "m1": 3, "m2": 6, "m3": 5}}
ALSO_GOOD = {"grades": {"m0": 8, "m1": 2, "m2": 6, "m3": 4}}
WILD = {"grades": {"m0": 1, "m1": 10, "m2": 6, "m3": 5}}


def disputed(campaign):
    hit = HIT.objects.get(campaign=campaign)
    workers = [UserFactory(password=None) for _ in range(3)]
    done = [submit(hit, w, a) for w, a in zip(workers, (GOOD, ALSO_GOOD, WILD), strict=True)]
    return hit, workers, done


def browser(user) -> Client:
    client = Client()
    client.force_login(user)
    return client


# --------------------------------------------------------------------------- queue


def test_queue_lists_disagreeing_grades_only_for_the_requesters_supervisors(
    requester, other_requester
):
    campaign = grade_campaign(owner_user=requester)
    calm = grade_campaign(owner_user=requester, title="calm")
    hit, _, _ = disputed(campaign)
    calm_hit = HIT.objects.get(campaign=calm)
    for _ in range(2):
        submit(calm_hit, UserFactory(password=None), GOOD)
    sup = UserFactory(username="sue")
    supervisor_grant(worker=sup, requester_user=requester)
    stranger_sup = UserFactory(username="sam")
    supervisor_grant(worker=stranger_sup, requester_user=other_requester)

    queue = adjudication_queue(user=sup)
    assert [item.hit.pk for item in queue] == [hit.pk]
    assert "spread 8 points" in queue[0].flag  # m0: 1..9, m1: 2..10
    assert adjudication_queue(user=stranger_sup) == []
    page = browser(sup).get("/hits/supervise/")
    assert page.status_code == 200
    assert f'data-hit="{hit.pk}"' in page.content.decode()


def test_platform_supervisor_sees_every_requesters_items(requester):
    campaign = grade_campaign(owner_user=requester)
    hit, _, _ = disputed(campaign)
    admin_made = UserFactory()
    supervisor_grant(worker=admin_made)  # no requester: platform-wide
    assert [i.hit.pk for i in adjudication_queue(user=admin_made)] == [hit.pk]


def test_non_supervisors_and_other_requesters_supervisors_are_refused(requester, other_requester):
    campaign = grade_campaign(owner_user=requester)
    hit, workers, done = disputed(campaign)
    worker = UserFactory()
    assert not is_supervisor(worker)
    assert browser(worker).get("/hits/supervise/").status_code == 403
    assert browser(worker).get(f"/hits/supervise/{hit.pk}/").status_code == 403
    stranger_sup = UserFactory()
    supervisor_grant(worker=stranger_sup, requester_user=other_requester)
    client = browser(stranger_sup)
    assert client.get(f"/hits/supervise/{hit.pk}/").status_code == 404
    posted = client.post(
        f"/hits/supervise/{hit.pk}/", {"choice": "reject_all", "reason": "all bad"}
    )
    assert posted.status_code == 404
    assert not Adjudication.objects.exists()
    assert {a.status for a in Assignment.objects.filter(hit=hit)} == {"submitted"}


# --------------------------------------------------------------------------- decisions


def test_choosing_an_answer_is_final_overrides_results_and_feeds_gold():
    robot, token = robot_with_token()
    campaign = grade_campaign(owner_client=robot)
    hit, workers, (good, also_good, wild) = disputed(campaign)
    sup = UserFactory()
    supervisor_grant(worker=sup, requester_client=robot)
    client = browser(sup)
    page = client.get(f"/hits/supervise/{hit.pk}/")
    assert page.status_code == 200
    html = page.content.decode()
    assert html.count('class="panel supervise-answer"') == 4  # three answers and the consensus
    response = client.post(
        f"/hits/supervise/{hit.pk}/",
        {"choice": f"answer:{good.pk}", "reason": "m0 is clearly the best model"},
    )
    assert response.status_code == 302
    decision = Adjudication.objects.get(hit=hit)
    assert (decision.supervisor, decision.decision, decision.assignment_id) == (
        sup,
        "answer",
        good.pk,
    )
    assert decision.reason == "m0 is clearly the best model"
    status = {a.pk: (a.status, a.feedback) for a in Assignment.objects.filter(hit=hit)}
    assert status[good.pk][0] == status[also_good.pk][0] == "approved"
    assert status[wild.pk] == ("rejected", "Rejected by a supervisor: m0 is clearly the best model")
    gold = {g.assignment_id: (g.correct, g.source) for g in GoldResult.objects.all()}
    assert gold == {
        good.pk: (True, "supervisor"),
        also_good.pk: (True, "supervisor"),
        wild.pk: (False, "supervisor"),
    }
    # final: a second decision is refused, and the item left the queue
    with pytest.raises(AdjudicationRefused):
        adjudication_decide(supervisor=sup, hit=hit, decision="reject_all", reason="changed")
    assert adjudication_queue(user=sup) == []
    # the robot's results show the decided answer instead of the aggregate
    api = APIClient()
    api.credentials(HTTP_AUTHORIZATION=f"Token {token}")
    row = api.get(f"/api/v1/campaigns/{campaign.pk}/results/").json()["results"][0]
    assert row["aggregate"] == {"adjudicated": True, "answer": GOOD}
    assert row["adjudication"]["reason"] == "m0 is clearly the best model"
    assert row["adjudication"]["assignment_id"] == good.pk


def test_reject_all_counts_against_every_worker_and_feeds_the_spam_rule(requester):
    campaign = grade_campaign(owner_user=requester, spam_min_gold=1, spam_max_upper=0.8)
    hit, workers, done = disputed(campaign)
    sup = UserFactory()
    supervisor_grant(worker=sup, requester_user=requester)
    adjudication_decide(supervisor=sup, hit=hit, decision="reject_all", reason="not graded")
    assert set(GoldResult.objects.values_list("correct", flat=True)) == {False}
    assert {a.status for a in Assignment.objects.filter(hit=hit)} == {"rejected"}
    # 0 right of 1: the Wilson upper bound (0.79) is below this campaign's 0.8
    assert WorkerBlock.objects.filter(worker__in=workers, requester_user=requester).count() == 3


def test_decisions_need_a_reason_a_choice_and_not_ones_own_work(requester):
    campaign = grade_campaign(owner_user=requester)
    hit, workers, done = disputed(campaign)
    sup = UserFactory()
    supervisor_grant(worker=sup, requester_user=requester)
    client = browser(sup)
    no_reason = client.post(f"/hits/supervise/{hit.pk}/", {"choice": "consensus", "reason": " "})
    assert no_reason.status_code == 400 and "Say why" in no_reason.content.decode()
    no_choice = client.post(f"/hits/supervise/{hit.pk}/", {"reason": "because"})
    assert no_choice.status_code == 400
    foreign = client.post(f"/hits/supervise/{hit.pk}/", {"choice": "answer:999", "reason": "x"})
    assert foreign.status_code == 400
    assert not Adjudication.objects.exists()
    supervisor_grant(worker=workers[0], requester_user=requester)
    with pytest.raises(AdjudicationRefused):
        adjudication_decide(supervisor=workers[0], hit=hit, decision="consensus", reason="mine")
    assert adjudication_queue(user=workers[0]) == []  # nobody judges their own work


def png(width=120, height=90) -> bytes:
    buf = io.BytesIO()
    PILImage.new("RGB", (width, height), (200, 180, 160)).save(buf, format="PNG")
    return buf.getvalue()


def circle(cx, cy, r, n=24):
    return [
        [
            round(cx + r * math.cos(2 * math.pi * k / n), 2),
            round(cy + r * math.sin(2 * math.pi * k / n), 2),
        ]
        for k in range(n)
    ]


def test_outline_consensus_decision_approves_the_agreeing_outlines():
    robot = RobotClientFactory()
    image, _ = image_store(upload=png(), client=robot)
    campaign = campaign_create(
        kind="outline",
        title="outline",
        assignments_per_hit=3,
        **TERMS,
        owner_client=robot,
        items=[HitItem(payload={"image_id": image.pk})],
        publish=True,
    )
    hit = HIT.objects.get(campaign=campaign)
    cup = circle(40, 40, 20)
    near = [[x + 1, y] for x, y in cup]
    elsewhere = circle(95, 60, 12)
    answers = [
        {"polygons": [{"name": "cup", "points": cup}], "all_done": True},
        {"polygons": [{"name": "cup", "points": near}], "all_done": True},
        {"polygons": [{"name": "mug", "points": elsewhere}], "all_done": True},
    ]
    done = [submit(hit, UserFactory(password=None), a) for a in answers]
    sup = UserFactory()
    supervisor_grant(worker=sup, requester_client=robot)
    (item,) = adjudication_queue(user=sup)
    assert "outlined by 1 of 3 workers" in item.flag
    decision = adjudication_decide(
        supervisor=sup, hit=hit, decision="consensus", reason="one cup", flag=item.flag
    )
    assert [p["name"] for p in decision.answer["polygons"]] == ["cup"]
    statuses = [Assignment.objects.get(pk=a.pk).status for a in done]
    assert statuses == ["approved", "approved", "rejected"]


def test_weak_categorical_consensus_is_listed(monkeypatch, requester):
    monkeypatch.setattr(YESNO, "categorical_label", lambda a, p: a["value"], raising=False)
    monkeypatch.setattr(YESNO, "categories", lambda p, c: ["yes", "no"], raising=False)
    campaign = CampaignFactory(owner_user=requester, assignments_per_hit=3)
    split, clear = HITFactory(campaign=campaign), HITFactory(campaign=campaign)
    for value in ("yes", "no"):
        submit(split, UserFactory(password=None), {"value": value})
    for _ in range(3):
        submit(clear, UserFactory(password=None), {"value": "yes"})
    sup = UserFactory()
    supervisor_grant(worker=sup, requester_user=requester)
    (item,) = adjudication_queue(user=sup)
    assert item.hit == split and "posterior" in item.flag


# --------------------------------------------------------------------------- trivial work


def test_the_same_grade_for_everything_is_rejected_with_a_reason_the_worker_sees(requester):
    campaign = grade_campaign(owner_user=requester)
    hit = HIT.objects.get(campaign=campaign)
    lazy = UserFactory()
    client = browser(lazy)
    assignment = assignment_accept(hit=hit, worker=lazy)
    response = client.post(
        f"/hits/assignments/{assignment.pk}/submit/",
        {"answer": '{"grades": {"m0": 5, "m1": 5, "m2": 5, "m3": 5}}'},
        follow=True,
    )
    assignment.refresh_from_db()
    assert assignment.status == "rejected"
    assert assignment.feedback.startswith("Rejected automatically: ")
    page = response.content.decode()
    assert "Your answer was not accepted" in page
    assert assignment.feedback.split(": ", 1)[1] in page  # in the message and on My work
    result = GoldResult.objects.get(assignment=assignment)
    assert (result.correct, result.source) == (False, "trivial")


def test_all_crops_in_one_bin_is_trivial_only_when_the_gold_says_otherwise(requester):
    crops = [{"id": f"c{i}", "image_url": f"/media/c{i}.png"} for i in range(4)]
    campaign = campaign_create(
        kind="group",
        title="group",
        assignments_per_hit=2,
        **TERMS,
        owner_user=requester,
        items=[
            HitItem(payload={"crops": crops}),
            HitItem(
                payload={"crops": crops},
                is_gold=True,
                gold_answer={"bins": [["c0", "c1"], ["c2", "c3"]]},
            ),
        ],
        publish=True,
    )
    plain, gold = HIT.objects.filter(campaign=campaign).order_by("is_gold")
    one_bin = {"bins": [["c0", "c1", "c2", "c3"]]}
    worker = UserFactory(password=None)
    kept = submit(plain, worker, one_bin)
    assert kept.status == "submitted"  # one object per tray is a fair answer without gold
    refused = submit(gold, worker, one_bin)
    assert refused.status == "rejected"
    assert "one bin" in refused.feedback


def test_all_done_without_outlines_on_a_gold_image_with_objects_is_rejected():
    robot = RobotClientFactory()
    image, _ = image_store(upload=png(), client=robot)
    cup = circle(40, 40, 20)
    campaign = campaign_create(
        kind="outline",
        title="outline gold",
        assignments_per_hit=1,
        **TERMS,
        owner_client=robot,
        items=[
            HitItem(
                payload={"image_id": image.pk},
                is_gold=True,
                gold_answer={"polygons": [{"name": "cup", "points": cup}], "all_done": True},
            )
        ],
        publish=True,
    )
    hit = HIT.objects.get(campaign=campaign)
    blank = submit(hit, UserFactory(password=None), {"polygons": [], "all_done": True})
    assert blank.status == "rejected"
    assert "has 1 object to outline" in blank.feedback
    assert GoldResult.objects.get(assignment=blank).correct is False


def test_a_supervisor_sees_the_queue_link_on_my_work(requester):
    sup = UserFactory()
    assert "my-supervise" not in browser(sup).get("/hits/mine/").content.decode()
    supervisor_grant(worker=sup, requester_user=requester)
    assert "my-supervise" in browser(sup).get("/hits/mine/").content.decode()
