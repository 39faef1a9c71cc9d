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
"""

from __future__ import annotations

from typing import Any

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
