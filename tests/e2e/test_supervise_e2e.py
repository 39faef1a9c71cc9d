"""The supervisor in Chromium: the adjudication queue lists a disputed grade set, the
supervisor opens it, sees the three answers drawn as bars, picks one, gives a reason and
decides; the queue is then empty and the decision is listed."""

from __future__ import annotations

import pytest

from hits.models import HIT, Adjudication, Assignment
from hits.services import assignment_accept, assignment_submit
from hits.services.grading import grading_campaign_create
from hits.services.supervision import supervisor_grant
from tests.e2e.conftest import login
from tests.factories import PASSWORD, UserFactory

expect = pytest.importorskip("playwright.sync_api").expect

pytestmark = [pytest.mark.e2e, pytest.mark.django_db(transaction=True)]


def test_a_supervisor_decides_a_disputed_grade_set(page):
    owner = UserFactory(username="owner", is_staff=True)
    items = [{"id": f"m{i}", "kind": "image", "url": f"/media/m{i}.png"} for i in range(4)]
    campaign = grading_campaign_create(
        owner_user=owner, items=items, repeats=1, seed=0, assignments_per_hit=3, publish=True
    )
    hit = HIT.objects.get(campaign=campaign)
    answers = [
        {"m0": 9, "m1": 3, "m2": 6, "m3": 5},
        {"m0": 8, "m1": 2, "m2": 6, "m3": 4},
        {"m0": 1, "m1": 10, "m2": 6, "m3": 5},
    ]
    done = []
    for grades in answers:
        a = assignment_accept(hit=hit, worker=UserFactory(password=None))
        done.append(assignment_submit(assignment=a, answer={"grades": grades}))
    sup = UserFactory(username="sue")
    supervisor_grant(worker=sup, requester_user=owner)

    login(page, "sue", PASSWORD)
    page.goto("/hits/supervise/")
    row = page.locator(f"#supervise-queue tr[data-hit='{hit.pk}']")
    expect(row).to_contain_text("spread")
    row.get_by_role("link").click()
    expect(page.locator(".supervise-answer")).to_have_count(4)
    page.locator(f"input[name=choice][value='answer:{done[0].pk}']").check()
    page.fill("#supervise-reason", "m0 is the best model")
    page.click("#supervise-submit")
    expect(page.locator("#supervise-empty")).to_be_visible()
    expect(page.locator("#supervise-decided")).to_contain_text("m0 is the best model")
    decision = Adjudication.objects.get(hit=hit)
    assert (decision.supervisor_id, decision.assignment_id) == (sup.pk, done[0].pk)
    assert Assignment.objects.get(pk=done[2].pk).status == "rejected"
