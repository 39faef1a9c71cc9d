"""Beat tasks: expiry, auto-approval and campaign lifetime -- idempotent."""

from __future__ import annotations

from datetime import timedelta

import pytest
from django.utils import timezone

from crowdplatform.celery import app as celery_app
from hits import tasks
from hits.models import Assignment, Campaign, LedgerEntry
from hits.services import assignment_reject, assignment_submit
from tests.hits.factories import AssignmentFactory, CampaignFactory, HITFactory

pytestmark = pytest.mark.django_db
S = Assignment.Status
PAST = timedelta(minutes=1)


def test_expire_task_expires_overdue_once():
    overdue = AssignmentFactory(accepted_at=timezone.now() - timedelta(hours=1))
    fresh = AssignmentFactory()
    assert tasks.expire_assignments.delay().get() == 1
    assert tasks.expire_assignments.delay().get() == 0
    overdue.refresh_from_db(), fresh.refresh_from_db()
    assert (overdue.status, fresh.status) == (S.EXPIRED, S.ACCEPTED)


def test_auto_approve_pays_once_and_skips_reviewed_work():
    campaign = CampaignFactory(auto_approval_delay=timedelta(0))
    due = assignment_submit(
        assignment=AssignmentFactory(hit=HITFactory(campaign=campaign)), answer={"value": "yes"}
    )
    rejected = assignment_submit(
        assignment=AssignmentFactory(hit=HITFactory(campaign=campaign)), answer={"value": "no"}
    )
    assignment_reject(assignment=rejected, feedback="wrong")
    later = CampaignFactory(auto_approval_delay=timedelta(days=3))
    waiting = assignment_submit(
        assignment=AssignmentFactory(hit=HITFactory(campaign=later)), answer={"value": "no"}
    )
    assert tasks.auto_approve.delay().get() == 1
    assert tasks.auto_approve.delay().get() == 0
    statuses = dict(Assignment.objects.values_list("pk", "status"))
    assert statuses == {due.pk: S.APPROVED, rejected.pk: S.REJECTED, waiting.pk: S.SUBMITTED}
    assert list(LedgerEntry.objects.values_list("assignment", "amount")) == [
        (due.pk, campaign.reward)
    ]


def test_finish_task_closes_campaigns_past_their_lifetime():
    over = CampaignFactory(expires_at=timezone.now() - PAST)
    paused_over = CampaignFactory(status="paused", expires_at=timezone.now() - PAST)
    running = CampaignFactory()
    assert tasks.finish_campaigns.delay().get() == 2
    assert tasks.finish_campaigns.delay().get() == 0
    statuses = dict(Campaign.objects.values_list("pk", "status"))
    assert statuses == {over.pk: "finished", paused_over.pk: "finished", running.pk: "published"}


def test_tasks_are_scheduled_on_beat():
    names = {entry["task"] for entry in celery_app.conf.beat_schedule.values()}
    assert {"hits.expire_assignments", "hits.auto_approve", "hits.finish_campaigns"} <= names
