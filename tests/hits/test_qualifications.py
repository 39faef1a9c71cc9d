"""Qualification gating: system values and requester-defined tests."""

from __future__ import annotations

from datetime import timedelta
from decimal import Decimal

import pytest
from django.test import Client
from django.utils import timezone

from hits.exceptions import HitRefused
from hits.models import (
    Assignment,
    QualificationQuestion,
    QualificationRequirement,
    QualificationType,
)
from hits.qualifications import worker_record
from hits.selectors import campaigns_available_for
from hits.services import assignment_accept, qualification_test_grade
from tests.hits.factories import AssignmentFactory, CampaignFactory, HITFactory

pytestmark = pytest.mark.django_db
S = Assignment.Status


def give_record(worker, approved: int, rejected: int) -> None:
    campaign = CampaignFactory()
    for status, n in ((S.APPROVED, approved), (S.REJECTED, rejected)):
        for _ in range(n):
            AssignmentFactory(
                hit=HITFactory(campaign=campaign),
                worker=worker,
                status=status,
                answer={"value": "yes"},
                submitted_at=timezone.now(),
            )


def gated(system: str = "", comparator: str = ">=", value=None, qtype=None):
    campaign = CampaignFactory(title=f"gated {system or qtype}")
    hit = HITFactory(campaign=campaign)
    QualificationRequirement.objects.create(
        campaign=campaign,
        system=system,
        qualification_type=qtype,
        comparator=comparator,
        value=None if value is None else Decimal(value),
    )
    return campaign, hit


def visible(worker) -> set[str]:
    return {o.campaign.title for o in campaigns_available_for(worker=worker)}


def test_worker_record_and_approval_rate(worker):
    assert worker_record(worker=worker).approval_rate == 100  # nothing reviewed yet
    give_record(worker, approved=8, rejected=2)
    record = worker_record(worker=worker)
    assert (record.approved, record.rejected, record.approval_rate) == (8, 2, Decimal("80.00"))


@pytest.mark.parametrize(
    ("system", "comparator", "value", "qualified"),
    [
        ("approval_rate", ">=", "90", False),
        ("approval_rate", ">=", "80", True),
        ("approval_rate", "<=", "80", True),
        ("approval_rate", "=", "80", True),
        ("approval_rate", "=", "90", False),
        ("approved_count", ">=", "8", True),
        ("approved_count", ">=", "9", False),
        ("approved_count", "exists", None, True),
    ],
)
def test_system_requirements_gate_list_and_accept(worker, system, comparator, value, qualified):
    give_record(worker, approved=8, rejected=2)
    campaign, hit = gated(system, comparator, value)
    assert (campaign.title in visible(worker)) is qualified
    if qualified:
        assert assignment_accept(hit=hit, worker=worker).status == S.ACCEPTED
    else:
        with pytest.raises(HitRefused) as exc:
            assignment_accept(hit=hit, worker=worker)
        assert exc.value.code == "not_qualified"
        assert "not qualified" in exc.value.message


def test_newcomer_passes_approval_rate_but_not_exists(worker):
    rate, _ = gated("approval_rate", ">=", "90")
    count, _ = gated("approved_count", "exists")
    assert visible(worker) == {rate.title}


@pytest.fixture
def colour_test(requester):
    qtype = QualificationType.objects.create(
        name="Colours", owner_user=requester, pass_mark=50, retake_delay=timedelta(hours=1)
    )
    q1 = QualificationQuestion.objects.create(
        qualification_type=qtype, text="Sky?", choices=["red", "blue"], correct_choice=1
    )
    q2 = QualificationQuestion.objects.create(
        qualification_type=qtype, text="Grass?", choices=["green", "blue"], correct_choice=0
    )
    return qtype, q1, q2


def test_test_based_qualification_fail_retake_pass(worker, colour_test):
    qtype, q1, q2 = colour_test
    campaign, hit = gated(qtype=qtype, comparator=">=", value="100")
    assert campaign.title not in visible(worker)

    now = timezone.now()
    failed = qualification_test_grade(
        qualification_type=qtype, worker=worker, choices={q1.pk: 0, q2.pk: 1}, now=now
    )
    assert (failed.score, failed.passed) == (0, False)
    with pytest.raises(HitRefused) as exc:  # retake delay not over
        qualification_test_grade(
            qualification_type=qtype,
            worker=worker,
            choices={q1.pk: 1},
            now=now + timedelta(minutes=5),
        )
    assert exc.value.code == "retake"
    half = qualification_test_grade(
        qualification_type=qtype, worker=worker, choices={q1.pk: 1}, now=now + timedelta(hours=2)
    )
    assert (half.score, half.passed, half.attempts) == (50, True, 2)
    assert campaign.title not in visible(worker)  # passed, but the campaign needs 100
    with pytest.raises(HitRefused):
        assignment_accept(hit=hit, worker=worker)


def test_passing_the_test_unlocks_the_campaign_through_the_pages(worker, colour_test):
    qtype, q1, q2 = colour_test
    campaign, hit = gated(qtype=qtype, comparator="exists")
    web = Client()
    web.force_login(worker)
    page = web.get("/hits/").content.decode()
    assert f"/hits/qualifications/{qtype.pk}/" in page  # pointed to the test
    form = web.get(f"/hits/qualifications/{qtype.pk}/").content.decode()
    assert "Sky?" in form and "Grass?" in form
    response = web.post(f"/hits/qualifications/{qtype.pk}/", {f"q{q1.pk}": 1, f"q{q2.pk}": 0})
    assert response["Location"] == "/hits/"
    assert campaign.title in visible(worker)
    assert web.post(f"/hits/{hit.pk}/accept/").status_code == 302
    assert Assignment.objects.filter(worker=worker, hit=hit).exists()
    # passed once: no retake
    again = web.get(f"/hits/qualifications/{qtype.pk}/")
    assert again["Location"] == "/hits/qualifications/"


def test_no_retake_when_the_type_forbids_it(worker, colour_test):
    qtype, q1, _ = colour_test
    qtype.retake_delay = None
    qtype.save()
    qualification_test_grade(qualification_type=qtype, worker=worker, choices={})
    with pytest.raises(HitRefused) as exc:
        qualification_test_grade(
            qualification_type=qtype,
            worker=worker,
            choices={q1.pk: 1},
            now=timezone.now() + timedelta(days=30),
        )
    assert "cannot be retaken" in exc.value.message
