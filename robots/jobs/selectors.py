"""Reads with rules for robot jobs: a robot sees its own jobs only."""

from __future__ import annotations

from django.db.models import QuerySet

from crowdplatform.accounts.models import RobotClient
from crowdplatform.core.tenancy import visible_to_client
from robots.jobs.models import RobotJob


def jobs_of_client(
    *, client: RobotClient, status: str | None = None, kind: str | None = None
) -> QuerySet[RobotJob]:
    """The client's jobs, oldest first (the order claims take them in)."""
    qs = visible_to_client(RobotJob.objects.all(), client)
    if status:
        qs = qs.filter(status=status)
    if kind:
        qs = qs.filter(kind=kind)
    return qs.order_by("created_at", "id")


def job_of_client(*, client: RobotClient, job_id: int) -> RobotJob | None:
    """One of the client's jobs, or None (someone else's job looks the same as none)."""
    return jobs_of_client(client=client).filter(pk=job_id).first()
