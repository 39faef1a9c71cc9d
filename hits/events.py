"""What the HIT machinery tells robot clients: ``assignment.submitted`` and ``campaign.finished``.

A robot client's campaign with a ``callback_url`` gets one webhook delivery per event
(:mod:`crowdplatform.webhooks`: signed with the client's secret, retried, at least once).
The delivery is created inside the transaction of the change (the submission's UPDATE,
the campaign's move to finished), so it exists exactly when the change does. Campaigns
of requesters (made in the admin) and campaigns without a ``callback_url`` get none.

Bodies (besides ``event`` and ``delivery_id``, added by the webhooks app)::

    {"campaign": {"id", "title", "kind", "status", "progress": {...}}}
    {"campaign": {...}, "assignment": {"id", "hit_id", "worker_id", "is_gold", "submitted_at"}}

``progress`` is :func:`hits.selectors.progress_of` as the change left it; ``worker_id`` is
the platform's id of the worker (never a username).

A robot client's campaign with an ``on_finish_job`` also gets that robot job when it
finishes (:func:`on_finished`): ``jobs.create`` is enqueued by name after the commit
(``hits`` may not import ``robots.jobs``), keyed ``campaign:<id>:finished``, so finishing
twice (or the finish of a campaign and the beat sweep racing) makes one job.
"""

from __future__ import annotations

from datetime import datetime, timedelta
from typing import Any

from django.db import transaction

from crowdplatform.celery import app as celery_app
from crowdplatform.core.jobspec import JobTrigger
from crowdplatform.webhooks.models import WebhookDelivery
from crowdplatform.webhooks.services import delivery_create

from .models import Assignment, Campaign
from .selectors import progress_of

EVENT_ASSIGNMENT_SUBMITTED = "assignment.submitted"
EVENT_CAMPAIGN_FINISHED = "campaign.finished"


def campaign_subject(campaign: Campaign | int) -> str:
    return f"campaign:{campaign if isinstance(campaign, int) else campaign.pk}"


def assignment_subject(assignment: Assignment | int) -> str:
    return f"assignment:{assignment if isinstance(assignment, int) else assignment.pk}"


def _notified(campaign: Campaign) -> bool:
    """Only robot clients' campaigns with a callback URL are told anything."""
    return bool(campaign.owner_client_id and campaign.callback_url)


def campaign_summary(campaign: Campaign) -> dict[str, Any]:
    """The campaign as an event reports it, read fresh from the database."""
    fresh = Campaign.objects.get(pk=campaign.pk)
    return {
        "id": fresh.pk,
        "title": fresh.title,
        "kind": fresh.kind,
        "status": fresh.status,
        "progress": progress_of(fresh),
    }


def delivery_for_submission(
    *, assignment: Assignment, campaign: Campaign
) -> WebhookDelivery | None:
    """Create (once) the ``assignment.submitted`` delivery; None when nobody is told."""
    if not _notified(campaign):
        return None
    return delivery_create(
        client=campaign.owner_client,
        event=EVENT_ASSIGNMENT_SUBMITTED,
        subject=assignment_subject(assignment),
        url=campaign.callback_url,
        data={
            "campaign": campaign_summary(campaign),
            "assignment": {
                "id": assignment.pk,
                "hit_id": assignment.hit_id,
                "worker_id": assignment.worker_id,
                "is_gold": bool(assignment.hit.is_gold),
                "submitted_at": (
                    assignment.submitted_at.isoformat() if assignment.submitted_at else None
                ),
            },
        },
    )


def delivery_for_finish(*, campaign: Campaign) -> WebhookDelivery | None:
    """Create (once) the ``campaign.finished`` delivery; None when nobody is told."""
    if not _notified(campaign):
        return None
    return delivery_create(
        client=campaign.owner_client,
        event=EVENT_CAMPAIGN_FINISHED,
        subject=campaign_subject(campaign),
        url=campaign.callback_url,
        data={"campaign": campaign_summary(campaign)},
    )


def job_key(campaign: Campaign | int) -> str:
    """The idempotency key of the job a campaign's finish dispatches."""
    return f"{campaign_subject(campaign)}:finished"


def finish_trigger(campaign: Campaign) -> JobTrigger | None:
    """The job the campaign's finish asks for (None: no ``on_finish_job``). The payload
    is the spec's plus ``"campaign": {"id", "title", "kind"}``."""
    spec = campaign.on_finish_job
    if not spec or not campaign.owner_client_id:
        return None
    payload = dict(spec.get("payload") or {})
    payload["campaign"] = {"id": campaign.pk, "title": campaign.title, "kind": campaign.kind}
    return JobTrigger(
        client_id=campaign.owner_client_id,
        kind=spec["kind"],
        key=job_key(campaign),
        payload=payload,
        source=campaign_subject(campaign),
    )


def job_for_finish(*, campaign: Campaign) -> JobTrigger | None:
    """Enqueue, after the commit, the ``jobs.create`` of the campaign's ``on_finish_job``
    (a failed enqueue is logged; ``jobs.dispatch_fired`` recovers it)."""
    trigger = finish_trigger(campaign)
    if trigger is None:
        return None
    kwargs = trigger.task_kwargs()
    transaction.on_commit(lambda: celery_app.signature("jobs.create").delay(**kwargs), robust=True)
    return trigger


def finished_triggers(since: datetime) -> list[JobTrigger]:
    """Every job asked for by a finished campaign (campaigns keep no finish time, so
    ``since`` bounds their creation instead, less their lifetime of at most a year)."""
    campaigns = Campaign.objects.filter(
        status=Campaign.Status.FINISHED,
        owner_client__isnull=False,
        on_finish_job__isnull=False,
        created_at__gte=since - timedelta(days=366),
    ).order_by("-id")[:5000]
    return [t for t in (finish_trigger(c) for c in campaigns) if t is not None]


def on_finished(*, campaign: Campaign) -> None:
    """Everything a finish tells the robot: the ``campaign.finished`` webhook and the job."""
    delivery_for_finish(campaign=campaign)
    job_for_finish(campaign=campaign)
