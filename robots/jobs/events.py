"""What robot jobs tell robot clients: the ``robot_job.created`` webhook.

The delivery is written by :func:`robots.jobs.services.job_create` in the transaction that
creates the job, so it exists exactly when the job does (see ``crowdplatform.webhooks``).
It goes to the robot's ``webhook_url``; a robot without one polls the queue instead.
"""

from __future__ import annotations

from typing import Any

from crowdplatform.webhooks.models import WebhookDelivery
from crowdplatform.webhooks.services import delivery_create
from robots.jobs.models import RobotJob

EVENT_CREATED = "robot_job.created"


def job_summary(job: RobotJob) -> dict[str, Any]:
    """The job as the webhook reports it (what a robot needs to decide to claim it)."""
    return {
        "id": job.pk,
        "kind": job.kind,
        "key": job.key,
        "source": job.source,
        "payload": job.payload,
        "status": job.status,
        "created_at": job.created_at.isoformat() if job.created_at else None,
    }


def delivery_for_creation(*, job: RobotJob) -> WebhookDelivery | None:
    """Create (once) the ``robot_job.created`` delivery; None when the robot has no
    ``webhook_url``. Call it inside the transaction that created the job."""
    client = job.client
    if not client.webhook_url:
        return None
    return delivery_create(
        client=client,
        event=EVENT_CREATED,
        subject=job.subject,
        url=client.webhook_url,
        data={"robot_job": job_summary(job)},
    )
