"""The requester's workplace: campaigns, upload, publish/pause/finish, review, bonus, block,
export -- through the Django test client, as a requester; workers and other requesters
are refused."""

from __future__ import annotations

import csv
import io
import json
from decimal import Decimal

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile
from django.test import Client
from django.utils import timezone

from hits.models import HIT, Assignment, Campaign, LedgerEntry, WorkerBlock
from tests.factories import UserFactory
from tests.hits.factories import AssignmentFactory, CampaignFactory, HITFactory

pytestmark = pytest.mark.django_db
S = Assignment.Status
CHANGELIST = "/admin/hits/assignment/"


def login(user) -> Client:
    client = Client()
    client.force_login(user)
    return client


@pytest.fixture
def desk(requester) -> Client:
    return login(requester)


def submitted_for(campaign, n: int, value: str = "yes") -> list[Assignment]:
    out = []
    for i in range(n):
        out.append(
            AssignmentFactory(
                hit=HITFactory(campaign=campaign),
                worker=UserFactory(username=f"{campaign.pk}-w{i}"),
                status=S.SUBMITTED,
                answer={"value": value, "comment": ""},
                submitted_at=timezone.now(),
            )
        )
    return out


def action(client: Client, url: str, name: str, objects, **extra):
    data = {"action": name, "_selected_action": [o.pk for o in objects], **extra}
    return client.post(url, data)


def campaign_form(**overrides):
    data = {
        "kind": "yesno",
        "title": "Admin-made",
        "description": "d",
        "instructions": "i",
        "reward": "0.20",
        "assignments_per_hit": 3,
        "assignment_duration": "00:10:00",
        "lifetime": "7 00:00:00",
        "auto_approval_delay": "3 00:00:00",
        "config": '{"strict": true}',
        "spam_min_gold": 3,
        "spam_max_upper": "0.4",
        "gold_share": "0.1",
        "overlap_confidence": "0.95",
        "overlap_max_width": "1.0",
        "requirements-TOTAL_FORMS": 1,
        "requirements-INITIAL_FORMS": 0,
        "requirements-0-system": "approval_rate",
        "requirements-0-comparator": ">=",
        "requirements-0-value": "90",
    }
    data.update(overrides)
    return data


def test_requester_creates_a_campaign_with_config_checked_by_the_kind(desk, requester):
    bad = desk.post("/admin/hits/campaign/add/", campaign_form(config='{"colour": 1}'))
    assert bad.status_code == 200 and "colour: unknown setting" in bad.content.decode()
    assert not Campaign.objects.exists()
    ok = desk.post("/admin/hits/campaign/add/", campaign_form())
    assert ok.status_code == 302, ok.content.decode()[:2000]
    campaign = Campaign.objects.get()
    assert (campaign.owner_user, campaign.status, campaign.config) == (
        requester,
        "draft",
        {"strict": True},
    )
    assert campaign.requirements.get().system == "approval_rate"


def upload(desk, campaign, name: str, content: str, **extra):
    return desk.post(
        f"/admin/hits/campaign/{campaign.pk}/upload/",
        {"file": SimpleUploadedFile(name, content.encode()), **extra},
    )


def test_bulk_upload_csv_and_json_all_or_nothing(desk, requester):
    campaign = CampaignFactory(owner_user=requester, status="draft")
    bad = upload(desk, campaign, "hits.csv", "question,note\nIs one odd?,a\n,b\nIs 3 odd?,\n")
    assert bad.status_code == 200
    assert "row[2].question: a non-empty question is required" in bad.content.decode()
    assert not HIT.objects.exists()
    broken = upload(desk, campaign, "hits.csv", "payload\n{not json\n")
    assert "row 1: column &#x27;payload&#x27; is not valid JSON" in broken.content.decode()

    ok = upload(desk, campaign, "hits.csv", "question\nIs one odd?\nIs two odd?\n")
    assert ok.status_code == 302
    assert sorted(HIT.objects.values_list("payload__question", flat=True)) == [
        "Is one odd?",
        "Is two odd?",
    ]
    rows = [
        {"question": "Plain?"},
        {"payload": {"question": "Is 4 even?"}, "is_gold": True, "gold_answer": {"value": "yes"}},
    ]
    ok = upload(desk, campaign, "more.json", json.dumps(rows))
    assert ok.status_code == 302
    gold = HIT.objects.get(is_gold=True)
    assert gold.gold_answer == {"value": "yes", "comment": ""}
    missing_gold = upload(desk, campaign, "g.json", json.dumps([{"question": "x?"}]), all_gold="on")
    assert "row[1].gold_answer" in missing_gold.content.decode()
    assert HIT.objects.count() == 4


def test_publish_pause_finish_on_many_rows(desk, requester):
    a = CampaignFactory(owner_user=requester, status="draft", published_at=None, expires_at=None)
    b = CampaignFactory(owner_user=requester, status="draft", published_at=None, expires_at=None)
    empty = CampaignFactory(owner_user=requester, status="draft", expires_at=None)
    HITFactory(campaign=a), HITFactory(campaign=b)
    response = action(desk, "/admin/hits/campaign/", "publish", [a, b, empty], index=0)
    assert response.status_code == 302
    statuses = dict(Campaign.objects.values_list("pk", "status"))
    assert statuses == {a.pk: "published", b.pk: "published", empty.pk: "draft"}
    a.refresh_from_db()
    assert a.expires_at - a.published_at == a.lifetime
    page = desk.get("/admin/hits/campaign/").content.decode()
    assert "has no HITs yet" in page
    action(desk, "/admin/hits/campaign/", "pause", [a, b], index=0)
    assert set(Campaign.objects.filter(pk__in=[a.pk, b.pk]).values_list("status", flat=True)) == {
        "paused"
    }
    action(desk, "/admin/hits/campaign/", "finish", [a], index=0)
    assert Campaign.objects.get(pk=a.pk).status == "finished"


def test_progress_column(desk, requester):
    campaign = CampaignFactory(owner_user=requester, assignments_per_hit=2, title="Counted")
    done = submitted_for(campaign, 3)
    Assignment.objects.filter(pk=done[0].pk).update(status=S.APPROVED)
    page = desk.get("/admin/hits/campaign/").content.decode()
    assert "1 · 2 / 6" in page  # 1 approved, 2 to review, 3 HITs x 2 needed


def test_review_list_renders_answers_and_approve_pays(desk, requester):
    campaign = CampaignFactory(owner_user=requester)
    subs = submitted_for(campaign, 3)
    page = desk.get(CHANGELIST + "?status__exact=submitted").content.decode()
    assert page.count('<strong class="yesno-answer">yes</strong>') == 3
    response = action(desk, CHANGELIST, "approve_selected", subs[:2], index=0)
    assert response.status_code == 302
    assert set(Assignment.objects.filter(status=S.APPROVED).values_list("pk", flat=True)) == {
        subs[0].pk,
        subs[1].pk,
    }
    assert LedgerEntry.objects.filter(kind="reward").count() == 2


def test_reject_needs_a_reason_through_an_intermediate_form(desk, requester):
    subs = submitted_for(CampaignFactory(owner_user=requester), 2)
    form = action(desk, CHANGELIST, "reject_selected", subs, index=0)
    assert form.status_code == 200 and 'name="reason"' in form.content.decode()
    assert not Assignment.objects.filter(status=S.REJECTED).exists()
    empty = action(desk, CHANGELIST, "reject_selected", subs, apply="Apply", reason="")
    assert empty.status_code == 200  # the form again, with its error
    done = action(
        desk, CHANGELIST, "reject_selected", subs, apply="Apply", reason="Answers at random"
    )
    assert done.status_code == 302
    assert set(Assignment.objects.values_list("status", "feedback")) == {
        (S.REJECTED, "Answers at random")
    }


def test_bonus_through_an_intermediate_form(desk, requester):
    subs = submitted_for(CampaignFactory(owner_user=requester), 2)
    form = action(desk, CHANGELIST, "bonus_selected", subs, index=0)
    assert 'name="amount"' in form.content.decode()
    bad = action(desk, CHANGELIST, "bonus_selected", subs, apply="Apply", amount="-1", reason="x")
    assert bad.status_code == 200 and not LedgerEntry.objects.exists()
    action(
        desk, CHANGELIST, "bonus_selected", subs, apply="Apply", amount="0.75", reason="Thorough"
    )
    bonuses = LedgerEntry.objects.filter(kind="bonus")
    assert sorted(bonuses.values_list("worker", flat=True)) == sorted(s.worker_id for s in subs)
    assert {b.amount for b in bonuses} == {Decimal("0.75")}


def test_block_workers_hides_the_requesters_hits(desk, requester):
    campaign = CampaignFactory(owner_user=requester)
    sub = submitted_for(campaign, 1)[0]
    action(desk, CHANGELIST, "block_workers", [sub], apply="Apply", reason="copy-paste answers")
    block = WorkerBlock.objects.get()
    assert (block.worker_id, block.requester_user, block.reason) == (
        sub.worker_id,
        requester,
        "copy-paste answers",
    )
    HITFactory(campaign=campaign)
    page = login(sub.worker).get("/hits/").content.decode()
    assert campaign.title not in page


def test_export_results_csv_and_json(desk, requester):
    campaign = CampaignFactory(owner_user=requester, title="Export me")
    subs = submitted_for(campaign, 2, value="no")
    AssignmentFactory(hit=HITFactory(campaign=campaign))  # accepted: not a result yet
    response = action(desk, "/admin/hits/campaign/", "export_results_csv", [campaign], index=0)
    assert response["Content-Type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(response.content.decode())))
    assert sorted(int(r["assignment_id"]) for r in rows) == sorted(s.pk for s in subs)
    assert json.loads(rows[0]["answer"]) == {"value": "no", "comment": ""}
    assert rows[0]["campaign"] == "Export me" and rows[0]["status"] == "submitted"
    response = action(desk, "/admin/hits/campaign/", "export_results_json", [campaign], index=0)
    data = json.loads(response.content)
    assert [d["answer"]["value"] for d in data] == ["no", "no"]
    selected = action(desk, CHANGELIST, "export_selected_json", subs[:1], index=0)
    assert [d["assignment_id"] for d in json.loads(selected.content)] == [subs[0].pk]


def test_review_page_shows_the_answer_and_approves_or_rejects(desk, requester):
    sub, other = submitted_for(CampaignFactory(owner_user=requester), 2)
    page = desk.get(f"{CHANGELIST}{sub.pk}/change/").content.decode()
    assert '<strong class="yesno-answer">yes</strong>' in page and 'id="review-approve"' in page
    desk.post(f"{CHANGELIST}{sub.pk}/review/", {"decision": "approve", "reason": "good"})
    sub.refresh_from_db()
    assert (sub.status, sub.feedback) == (S.APPROVED, "good")
    desk.post(f"{CHANGELIST}{other.pk}/review/", {"decision": "reject", "reason": ""})
    assert Assignment.objects.get(pk=other.pk).status == S.SUBMITTED  # a reason is required
    desk.post(f"{CHANGELIST}{other.pk}/review/", {"decision": "reject", "reason": "blank"})
    assert Assignment.objects.get(pk=other.pk).status == S.REJECTED


def test_robot_campaigns_are_managed_by_the_robots_owner(robot):
    client, _ = robot
    campaign = CampaignFactory(owner_user=None, owner_client=client, title="Robot's own")
    owner = client.owner
    owner.is_staff = True
    owner.save()
    from crowdplatform.accounts.services import requester_group_ensure

    owner.groups.add(requester_group_ensure())
    assert "Robot&#x27;s own" in login(owner).get("/admin/hits/campaign/").content.decode()
    sub = submitted_for(campaign, 1)[0]
    action(login(owner), CHANGELIST, "block_workers", [sub], apply="Apply", reason="spam")
    assert WorkerBlock.objects.get().requester_client == client


def test_workers_and_other_requesters_are_refused(worker, other_requester, requester):
    campaign = CampaignFactory(owner_user=requester, title="Private campaign")
    sub = submitted_for(campaign, 1)[0]
    anonymous_like = login(worker)  # a worker is not staff: the admin sends them to log in
    for url in ("/admin/hits/campaign/", CHANGELIST, f"{CHANGELIST}{sub.pk}/change/"):
        response = anonymous_like.get(url)
        assert response.status_code == 302 and "/admin/login/" in response["Location"]
    stranger = login(other_requester)
    assert "Private campaign" not in stranger.get("/admin/hits/campaign/").content.decode()
    assert f"{CHANGELIST}{sub.pk}/" not in stranger.get(CHANGELIST).content.decode()
    assert stranger.get(f"{CHANGELIST}{sub.pk}/change/").status_code == 302  # "does not exist"
    assert (
        stranger.post(f"{CHANGELIST}{sub.pk}/review/", {"decision": "approve"}).status_code == 404
    )
    assert stranger.get(f"/admin/hits/campaign/{campaign.pk}/upload/").status_code == 404
    action(stranger, CHANGELIST, "approve_selected", [sub], index=0)
    action(stranger, "/admin/hits/campaign/", "finish", [campaign], index=0)
    sub.refresh_from_db(), campaign.refresh_from_db()
    assert (sub.status, campaign.status) == (S.SUBMITTED, "published")
    assert not LedgerEntry.objects.exists()


def test_config_change_must_fit_the_existing_hits(desk, requester):
    campaign = CampaignFactory(owner_user=requester, kind="build", config={"specified": "full"})
    HIT.objects.create(
        campaign=campaign, payload={"class_name": "house", "part_names": ["roof", "", "", ""]}
    )
    form = campaign_form(
        kind="build",
        config='{"specified": "partial"}',
        **{"requirements-TOTAL_FORMS": 0},
    )
    response = desk.post(f"/admin/hits/campaign/{campaign.pk}/change/", form)
    assert response.status_code == 200
    assert "does not fit this config: part_names" in response.content.decode()
    campaign.refresh_from_db()
    assert campaign.config == {"specified": "full"}


def test_export_approved_demonstrations_of_build_campaigns(desk, requester):
    from tests.hits import factories_kinds as kinds

    campaign = kinds.CampaignFactory(owner_user=requester)
    approved = kinds.AssignmentFactory(hit=kinds.HITFactory(campaign=campaign))
    kinds.AssignmentFactory(hit=kinds.HITFactory(campaign=campaign), status="rejected")
    url = "/admin/hits/campaign/"
    response = action(desk, url, "export_demonstrations_csv", [campaign], index=0)
    assert response["Content-Type"].startswith("text/csv")
    assert "demonstrations-" in response["Content-Disposition"]
    rows = list(csv.DictReader(io.StringIO(response.content.decode())))
    assert [row["key"] for row in rows] == [f"assignment:{approved.pk}"]
    response = action(desk, url, "export_demonstrations_json", [campaign], index=0)
    data = json.loads(response.content)
    assert len(data) == 1 and data[0]["class_name"] == "house"
    assert len(data[0]["grid"]) == 81
