"""Worker pages: list, preview, accept, task, submit, return, my work -- and the refusals."""

from __future__ import annotations

import json
from datetime import timedelta
from decimal import Decimal

import pytest
from django.contrib.messages import get_messages
from django.db import connection
from django.test import Client
from django.test.utils import CaptureQueriesContext
from django.utils import timezone

from hits.models import Assignment, QualificationRequirement
from hits.selectors import hit_next_for
from hits.services import assignment_approve, worker_block_for_campaign, worker_bonus
from tests.factories import UserFactory
from tests.hits.factories import AssignmentFactory, CampaignFactory, HITFactory

pytestmark = pytest.mark.django_db
S = Assignment.Status


@pytest.fixture
def web(worker) -> Client:
    client = Client()
    client.force_login(worker)
    return client


def messages_of(response) -> list[str]:
    return [str(m) for m in get_messages(response.wsgi_request)]


def test_pages_need_a_login():
    hit = HITFactory()
    for url in ("/hits/", "/hits/mine/", f"/hits/{hit.pk}/"):
        response = Client().get(url)
        assert response.status_code == 302 and "/accounts/login/" in response["Location"]


def test_list_groups_hits_by_campaign_with_reward_time_and_count(web):
    campaign = CampaignFactory(title="Is it even?", reward=Decimal("0.25"))
    HITFactory.create_batch(3, campaign=campaign)
    CampaignFactory(title="Draft one", status="draft")
    page = web.get("/hits/").content.decode()
    assert "Is it even?" in page and "Draft one" not in page
    assert "$0.25" in page and "10 min" in page
    assert '<dd class="hit-available">3</dd>' in page


def test_preview_shows_the_hit_accept_would_give_in_a_query_count_not_growing_with_campaigns(
    web, worker
):
    """The Preview button of each campaign is hit_next_for's choice (gold when the
    worker's schedule says so, else the oldest plain HIT), in a constant query count."""
    gold_answer = {"value": "yes", "comment": ""}
    campaigns = []

    def campaign_with_hits() -> None:
        campaign = CampaignFactory()
        HITFactory(campaign=campaign, is_gold=True, gold_answer=gold_answer)
        HITFactory.create_batch(2, campaign=campaign)
        campaigns.append(campaign)

    def previews_match(page: str) -> None:
        for campaign in campaigns:
            nxt = hit_next_for(worker=worker, campaign=campaign)
            assert nxt is not None and f'href="/hits/{nxt.pk}/"' in page

    campaign_with_hits()
    with CaptureQueriesContext(connection) as one:
        page = web.get("/hits/").content.decode()
    previews_match(page)
    for _ in range(4):
        campaign_with_hits()
    with CaptureQueriesContext(connection) as five:
        page = web.get("/hits/").content.decode()
    assert page.count('class="hit-offer"') == 5
    assert len(five) == len(one)
    previews_match(page)
    for campaign in campaigns:  # taken: the preview moves on with the schedule
        AssignmentFactory(hit=hit_next_for(worker=worker, campaign=campaign), worker=worker)
    previews_match(web.get("/hits/").content.decode())
    only_gold = CampaignFactory()
    left = HITFactory(campaign=only_gold, is_gold=True, gold_answer=gold_answer)
    assert f'href="/hits/{left.pk}/"' in web.get("/hits/").content.decode()


def test_preview_accept_submit_flow(web, worker):
    hit = HITFactory(payload={"question": "Is the sky blue?"})
    preview = web.get(f"/hits/{hit.pk}/")
    body = preview.content.decode()
    assert preview.status_code == 200
    assert "Is the sky blue?" in body and 'data-preview="1"' in body
    assert 'id="hit-submit" class="button" disabled' in body
    accepted = web.post(f"/hits/{hit.pk}/accept/")
    assignment = Assignment.objects.get(hit=hit, worker=worker)
    assert accepted["Location"] == f"/hits/assignments/{assignment.pk}/"
    task = web.get(accepted["Location"]).content.decode()
    assert (
        'data-preview="0"' in task and f'action="/hits/assignments/{assignment.pk}/submit/"' in task
    )
    assert 'id="hit-answer"' in task and 'id="hit-return"' in task
    done = web.post(
        f"/hits/assignments/{assignment.pk}/submit/", {"answer": json.dumps({"value": "yes"})}
    )
    assert done.status_code == 302 and done["Location"] == "/hits/"
    assert any("Submitted" in m for m in messages_of(done))
    assignment.refresh_from_db()
    assert assignment.status == S.SUBMITTED and assignment.answer["value"] == "yes"


def test_submit_and_do_another_accepts_the_next_hit(web, worker):
    campaign = CampaignFactory()
    first, second = HITFactory(campaign=campaign), HITFactory(campaign=campaign)
    web.post(f"/hits/campaigns/{campaign.pk}/accept-next/")
    a = Assignment.objects.get(worker=worker)
    assert a.hit == first
    response = web.post(
        f"/hits/assignments/{a.pk}/submit/", {"answer": '{"value": "no"}', "next": "1"}
    )
    b = Assignment.objects.get(worker=worker, hit=second)
    assert response["Location"] == f"/hits/assignments/{b.pk}/"


def test_bad_answer_rerenders_with_the_field_named(web, worker):
    a = AssignmentFactory(worker=worker)
    response = web.post(f"/hits/assignments/{a.pk}/submit/", {"answer": '{"value": "maybe"}'})
    assert response.status_code == 400
    assert "value: answer yes or no" in response.content.decode()
    response = web.post(f"/hits/assignments/{a.pk}/submit/", {"answer": "not json"})
    assert "not valid JSON" in response.content.decode()
    a.refresh_from_db()
    assert a.status == S.ACCEPTED


def test_return_and_refusals_have_clear_messages(web, worker):
    a = AssignmentFactory(worker=worker)
    response = web.post(f"/hits/assignments/{a.pk}/return/")
    assert any("returned" in m for m in messages_of(response))
    again = web.post(f"/hits/{a.hit_id}/accept/")
    assert any("already worked on this HIT" in m for m in messages_of(again))

    full = HITFactory(campaign=CampaignFactory(assignments_per_hit=1))
    AssignmentFactory(hit=full)
    assert any(
        "all the workers it needs" in m for m in messages_of(web.post(f"/hits/{full.pk}/accept/"))
    )

    paused = HITFactory(campaign=CampaignFactory(status="paused"))
    assert any("paused" in m for m in messages_of(web.post(f"/hits/{paused.pk}/accept/")))

    ended = HITFactory(campaign=CampaignFactory(expires_at=timezone.now() - timedelta(hours=1)))
    assert any("has ended" in m for m in messages_of(web.post(f"/hits/{ended.pk}/accept/")))


def test_expired_assignment_page_says_so_and_offers_to_take_it_up_again(web, worker):
    a = AssignmentFactory(worker=worker, accepted_at=timezone.now() - timedelta(hours=1))
    response = web.get(f"/hits/assignments/{a.pk}/")
    assert response.status_code == 200
    page = response.content.decode()
    assert "Time is up: this assignment expired" in page
    assert f'action="/hits/assignments/{a.pk}/reaccept/"' in page
    a.refresh_from_db()
    assert a.status == S.EXPIRED


def test_a_late_submit_keeps_the_work_on_the_page_and_records_nothing(web, worker):
    a = AssignmentFactory(worker=worker, accepted_at=timezone.now() - timedelta(hours=1))
    late = web.post(
        f"/hits/assignments/{a.pk}/submit/", {"answer": '{"value": "yes", "comment": "mine"}'}
    )
    assert late.status_code == 409
    page = late.content.decode()
    assert "Time is up: this assignment expired before it was submitted" in page
    assert "your work is kept on this page" in page
    kept = "{&quot;value&quot;: &quot;yes&quot;, &quot;comment&quot;: &quot;mine&quot;}"
    assert f'id="hit-answer" value="{kept}"' in page  # the kind's page shows it again
    assert f'value="{kept}" id="hit-reaccept-answer"' in page  # and it goes along
    a.refresh_from_db()
    assert a.status == S.EXPIRED and a.answer is None


def test_taking_an_expired_hit_up_again_brings_the_work_back(web, worker):
    a = AssignmentFactory(worker=worker, accepted_at=timezone.now() - timedelta(hours=1))
    web.get(f"/hits/assignments/{a.pk}/")  # expires it
    answer = '{"value": "no", "comment": "kept"}'
    response = web.post(f"/hits/assignments/{a.pk}/reaccept/", {"answer": answer})
    assert response["Location"] == f"/hits/assignments/{a.pk}/"
    a.refresh_from_db()
    assert a.status == S.ACCEPTED and a.deadline > timezone.now() + timedelta(minutes=5)
    page = web.get(f"/hits/assignments/{a.pk}/").content.decode()
    assert "&quot;kept&quot;" in page  # the work, back in the form
    assert web.post(f"/hits/assignments/{a.pk}/submit/", {"answer": answer}).status_code == 302
    a.refresh_from_db()
    assert a.status == S.SUBMITTED and a.answer == {"value": "no", "comment": "kept"}


def test_no_free_slot_means_no_second_chance_but_the_work_stays_on_screen(web, worker):
    hit = HITFactory(campaign=CampaignFactory(assignments_per_hit=1))
    mine = AssignmentFactory(
        hit=hit, worker=worker, status=S.EXPIRED, accepted_at=timezone.now() - timedelta(hours=1)
    )
    AssignmentFactory(hit=hit)  # someone else took the slot
    response = web.post(f"/hits/assignments/{mine.pk}/reaccept/", {"answer": '{"value": "yes"}'})
    assert response.status_code == 409
    assert "Every slot of this HIT is taken" in " ".join(messages_of(response))
    assert "&quot;yes&quot;" in response.content.decode()
    mine.refresh_from_db()
    assert mine.status == S.EXPIRED


def test_nobody_takes_up_another_workers_assignment_or_a_submitted_one(web, worker):
    theirs = AssignmentFactory(status=S.EXPIRED, accepted_at=timezone.now() - timedelta(hours=1))
    assert web.post(f"/hits/assignments/{theirs.pk}/reaccept/").status_code == 404
    done = AssignmentFactory(
        worker=worker, status=S.SUBMITTED, answer={"value": "yes"}, submitted_at=timezone.now()
    )
    response = web.post(f"/hits/assignments/{done.pk}/reaccept/")
    assert "cannot be taken up again" in " ".join(messages_of(response))
    done.refresh_from_db()
    assert done.status == S.SUBMITTED
    assert Client().post(f"/hits/assignments/{done.pk}/reaccept/").status_code == 302  # login


def test_blocked_worker_sees_nothing_of_that_requester_and_cannot_accept(web, worker):
    campaign = CampaignFactory(title="Blocked requester")
    hit = HITFactory(campaign=campaign)
    open_elsewhere = CampaignFactory(title="Other requester")
    HITFactory(campaign=open_elsewhere)
    worker_block_for_campaign(campaign=campaign, worker=worker, reason="spam")
    page = web.get("/hits/").content.decode()
    assert "Blocked requester" not in page and "Other requester" in page
    response = web.post(f"/hits/{hit.pk}/accept/")
    assert any("does not accept your work" in m for m in messages_of(response))
    assert any("does not accept" in m for m in messages_of(web.get(f"/hits/{hit.pk}/")))
    assert not Assignment.objects.filter(worker=worker).exists()


def test_unqualified_worker_does_not_see_the_campaign(web, worker):
    campaign = CampaignFactory(title="Experts only")
    hit = HITFactory(campaign=campaign)
    QualificationRequirement.objects.create(
        campaign=campaign, system="approved_count", comparator=">=", value=5
    )
    page = web.get("/hits/").content.decode()
    assert "Experts only" not in page.split("not qualified for yet")[0]
    assert "number of approved HITs must be at least 5" in page
    response = web.post(f"/hits/{hit.pk}/accept/")
    assert any("not qualified" in m for m in messages_of(response))


def test_someone_elses_assignment_is_404(web):
    other = AssignmentFactory(worker=UserFactory(username="bob"))
    assert web.get(f"/hits/assignments/{other.pk}/").status_code == 404
    assert web.post(f"/hits/assignments/{other.pk}/submit/", {"answer": "{}"}).status_code == 404
    assert web.post(f"/hits/assignments/{other.pk}/return/").status_code == 404
    other.refresh_from_db()
    assert other.status == S.ACCEPTED


def test_my_work_shows_statuses_and_earnings(web, worker):
    approved = AssignmentFactory(
        worker=worker, status=S.SUBMITTED, answer={"value": "yes"}, submitted_at=timezone.now()
    )
    assignment_approve(assignment=approved)
    worker_bonus(assignment=approved, amount=Decimal("0.50"), reason="great")
    AssignmentFactory(worker=worker)
    page = web.get("/hits/mine/").content.decode()
    assert 'id="earnings-total">$0.60<' in page  # 0.10 reward + 0.50 bonus
    assert "approved" in page and "accepted" in page
    profile = web.get("/accounts/profile/").content.decode()
    assert "Work record" in profile and ">$0.60</dd>" in profile


def test_a_double_click_on_accept_lands_on_the_new_assignment(web, worker, monkeypatch):
    """The second click waited for the HIT's lock while the first created the assignment:
    it goes to that assignment, not to "You have already worked on this HIT"."""
    from hits import views

    hit = HITFactory()
    first = web.post(f"/hits/{hit.pk}/accept/")
    assignment = Assignment.objects.get(hit=hit, worker=worker)
    real = views.assignment_active_of
    calls = {"n": 0}

    def raced(**kwargs):  # the second request checked before the first one committed
        calls["n"] += 1
        return None if calls["n"] == 1 else real(**kwargs)

    monkeypatch.setattr(views, "assignment_active_of", raced)
    second = web.post(f"/hits/{hit.pk}/accept/")
    assert first["Location"] == second["Location"] == f"/hits/assignments/{assignment.pk}/"
    assert not any("already worked" in m for m in messages_of(second))
    assert Assignment.objects.filter(hit=hit, worker=worker).count() == 1
