"""Writes of robot jobs: create, claim, report progress, finish, cancel, requeue.

Every state change is a conditional UPDATE (``... WHERE status IN (...) AND claim_id = ...``)
and the number of rows says whether this call made it (ADR 0005); no lock is held across
a request and nothing here does network I/O (the webhook is an outbox row).

* :func:`job_create` -- once per ``(client, key)``: a trigger that fires twice makes one
  job. With the robot's ``webhook_url`` set, the ``robot_job.created`` delivery is written
  in the same transaction.
* :func:`job_claim` -- the robot's claim, named by a ``claim_id`` it chose: the oldest
  pending jobs of that robot become ``claimed`` under a lease. The same ``claim_id`` again
  returns the same jobs (a retry after a lost response claims nothing more). Two claims
  running at once never get the same job: candidates are locked with
  ``FOR UPDATE SKIP LOCKED`` (PostgreSQL) and taken with an UPDATE that re-checks
  ``status = 'pending'``.
* :func:`job_progress` -- stores the progress, makes the job ``running`` and renews the lease.
* :func:`job_finish` -- ``done`` or ``failed`` with an outcome. The same outcome again
  changes nothing; another one after the job finished is a :class:`RobotJobConflict`.
* :func:`jobs_requeue_expired` -- (beat) jobs whose lease ran out go back to ``pending``,
  or to ``failed`` after ``ROBOT_JOB_MAX_ATTEMPTS`` claims.
* :func:`jobs_dispatch_fired` -- (beat) the jobs asked for by triggers that fired (labels
  accepted, campaigns finished: the sources registered in
  :mod:`crowdplatform.core.jobspec`) and whose enqueue was lost are created now.
"""

from __future__ import annotations

import json
import uuid
from datetime import datetime, timedelta
from typing import Any

from django.conf import settings
from django.db import transaction
from django.db.models import F
from django.utils import timezone

from crowdplatform.accounts.models import RobotClient, RobotToken
from crowdplatform.core.errors import Conflict, InvalidInput, NotFound
from crowdplatform.core.jobspec import trigger_sources
from robots.jobs.events import delivery_for_creation
from robots.jobs.models import RobotJob

S = RobotJob.Status

#: Largest payload, progress or outcome (its compact JSON, in bytes).
MAX_JSON_BYTES = 64 * 1024
#: Most jobs one claim may take.
MAX_CLAIM = 20
#: How far back :func:`jobs_dispatch_fired` looks for triggers that fired.
TRIGGER_LOOKBACK = timedelta(days=1)


class RobotJobNotFound(NotFound):
    """No such job for this robot (another robot's job looks the same)."""

    default_code = "robot_job_not_found"


class RobotJobConflict(Conflict):
    """The job's state forbids the report: finished, cancelled, not claimed, or held by
    another claim. ``code`` says which; the body carries the job's ``status``."""

    default_code = "robot_job_conflict"


def _conflict(job: RobotJob, detail: str, code: str) -> RobotJobConflict:
    return RobotJobConflict(detail, code=code, extra={"status": job.status})


def json_object_check(value: Any, *, field: str) -> dict[str, Any]:
    """``value`` as a JSON object of at most :data:`MAX_JSON_BYTES`, or InvalidInput."""
    if not isinstance(value, dict):
        raise InvalidInput("Must be a JSON object.", field=field)
    try:
        size = len(json.dumps(value, separators=(",", ":"), allow_nan=False).encode("utf-8"))
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"Not valid JSON: {exc}.", field=field) from None
    if size > MAX_JSON_BYTES:
        raise InvalidInput(f"At most {MAX_JSON_BYTES} bytes of JSON ({size} given).", field=field)
    return value


def _own(*, client: RobotClient, job_id: int) -> RobotJob:
    job = RobotJob.objects.filter(pk=job_id, client=client).first()
    if job is None:
        raise RobotJobNotFound("Not found.")
    return job


# --- creation ------------------------------------------------------------------------------


def job_create(
    *,
    client: RobotClient,
    kind: str,
    payload: dict[str, Any] | None = None,
    key: str | None = None,
    source: str = "",
) -> tuple[RobotJob, bool]:
    """Create a job for ``client`` once per ``key``; returns ``(job, created)``.

    Without a ``key`` a fresh one is drawn (the job is then never deduplicated). The same
    key with the same kind and payload returns the existing job (``created`` false) and
    sends nothing; with another kind or payload it is a :class:`RobotJobConflict`.
    """
    if kind not in RobotJob.Kind.values:
        raise InvalidInput(f"Choose one of {', '.join(RobotJob.Kind.values)}.", field="kind")
    payload = json_object_check({} if payload is None else payload, field="payload")
    key = key if key else uuid.uuid4().hex
    if len(key) > 100:
        raise InvalidInput("At most 100 characters.", field="key")
    with transaction.atomic():
        job, created = RobotJob.objects.select_related("client").get_or_create(
            client=client,
            key=key,
            defaults={"kind": kind, "payload": payload, "source": source[:64]},
        )
        if not created:
            if job.kind != kind or job.payload != payload:
                raise _conflict(
                    job,
                    f"Job key {key!r} is already used by another job of this robot.",
                    "key_conflict",
                )
            return job, False
        delivery_for_creation(job=job)
    return job, True


# --- the robot's side ------------------------------------------------------------------------


def lease_seconds_check(lease_seconds: int | None) -> int:
    """The lease a claim gets: ``ROBOT_JOB_LEASE_SECONDS`` by default, at most
    ``ROBOT_JOB_MAX_LEASE_SECONDS``."""
    if lease_seconds is None:
        return int(settings.ROBOT_JOB_LEASE_SECONDS)
    longest = int(settings.ROBOT_JOB_MAX_LEASE_SECONDS)
    if not 1 <= lease_seconds <= longest:
        raise InvalidInput(f"Between 1 and {longest} seconds.", field="lease_seconds")
    return int(lease_seconds)


def jobs_of_claim(*, client: RobotClient, claim_id: str) -> list[RobotJob]:
    return list(
        RobotJob.objects.filter(client=client, claim_id=claim_id).order_by("created_at", "id")
    )


def job_claim(
    *,
    client: RobotClient,
    claim_id: str,
    lease_seconds: int | None = None,
    limit: int = 1,
    kinds: list[str] | None = None,
    token: RobotToken | None = None,
    now: datetime | None = None,
) -> list[RobotJob]:
    """Claim up to ``limit`` of the oldest pending jobs of ``client`` (of ``kinds``, if
    given) under a lease; returns them (an empty list when none is pending).

    Idempotent: when jobs are already attributed to ``claim_id`` they are returned as
    they are now and nothing more is claimed. Each claim counts as an attempt of its jobs.
    """
    if not claim_id or len(claim_id) > 64:
        raise InvalidInput("Give a claim id of 1 to 64 characters.", field="claim_id")
    if not 1 <= limit <= MAX_CLAIM:
        raise InvalidInput(f"Between 1 and {MAX_CLAIM}.", field="limit")
    lease = lease_seconds_check(lease_seconds)
    held = jobs_of_claim(client=client, claim_id=claim_id)
    if held:
        return held
    now = now or timezone.now()
    jobs_requeue_expired(client=client, now=now)  # the robot's own lapsed leases first
    with transaction.atomic():
        pending = RobotJob.objects.filter(client=client, status=S.PENDING)
        if kinds:
            pending = pending.filter(kind__in=kinds)
        ids = list(
            pending.order_by("created_at", "id")
            .select_for_update(skip_locked=True)
            .values_list("pk", flat=True)[:limit]
        )
        if ids:
            RobotJob.objects.filter(pk__in=ids, status=S.PENDING).update(
                status=S.CLAIMED,
                claim_id=claim_id,
                claimed_by=token,
                attempts=F("attempts") + 1,
                lease_seconds=lease,
                lease_until=now + timedelta(seconds=lease),
                claimed_at=now,
                started_at=None,
            )
    return jobs_of_claim(client=client, claim_id=claim_id)


def _check_holder(job: RobotJob, claim_id: str | None, *, reporting: str) -> None:
    """Raise unless ``job`` is held (claimed or running), by ``claim_id`` when given."""
    if job.status == S.CANCELLED:
        raise _conflict(job, "The job was cancelled: stop working on it.", "cancelled")
    if job.status in (S.DONE, S.FAILED):
        raise _conflict(job, f"The job is {job.status} already.", "finished")
    if job.status == S.PENDING:
        raise _conflict(
            job,
            f"The job is not claimed (its lease may have run out): claim it before {reporting}.",
            "not_claimed",
        )
    if claim_id and job.claim_id != claim_id:
        raise _lost(job)


def job_progress(
    *,
    client: RobotClient,
    job_id: int,
    progress: dict[str, Any],
    claim_id: str | None = None,
    now: datetime | None = None,
) -> RobotJob:
    """Store the job's progress (it replaces the last report), make it ``running`` and
    renew its lease by the claim's lease length."""
    progress = json_object_check(progress, field="progress")
    job = _own(client=client, job_id=job_id)
    _check_holder(job, claim_id, reporting="reporting progress")
    now = now or timezone.now()
    lease = job.lease_seconds or int(settings.ROBOT_JOB_LEASE_SECONDS)
    changed = RobotJob.objects.filter(
        pk=job.pk, status__in=RobotJob.ACTIVE, claim_id=job.claim_id
    ).update(
        status=S.RUNNING,
        progress=progress,
        lease_until=now + timedelta(seconds=lease),
        started_at=job.started_at or now,
    )
    job.refresh_from_db()
    if not changed:  # finished, cancelled or requeued (and maybe claimed again) meanwhile
        _check_holder(job, claim_id, reporting="reporting progress")
        raise _lost(job)
    return job


def job_finish(
    *,
    client: RobotClient,
    job_id: int,
    status: str,
    outcome: dict[str, Any] | None = None,
    claim_id: str | None = None,
    now: datetime | None = None,
) -> tuple[RobotJob, bool]:
    """Finish a held job as ``done`` or ``failed`` with ``outcome``; returns
    ``(job, changed)``.

    Idempotent: a job already finished with this status and outcome is returned unchanged
    (``changed`` false). Another status or outcome after it finished, a report on a
    cancelled or pending job, or one from a claim that no longer holds it is a
    :class:`RobotJobConflict`.
    """
    if status not in (S.DONE, S.FAILED):
        raise InvalidInput("Choose done or failed.", field="status")
    outcome = json_object_check({} if outcome is None else outcome, field="outcome")
    job = _own(client=client, job_id=job_id)
    if _finished_alike(job, status, outcome, claim_id):
        return job, False
    changed = RobotJob.objects.filter(
        pk=job.pk, status__in=RobotJob.ACTIVE, claim_id=job.claim_id
    ).update(status=status, outcome=outcome, finished_at=now or timezone.now(), lease_until=None)
    job.refresh_from_db()
    if changed:
        return job, True
    if _finished_alike(job, status, outcome, claim_id):  # the same report won the race
        return job, False
    raise _lost(job)


def _finished_alike(
    job: RobotJob, status: str, outcome: dict[str, Any], claim_id: str | None
) -> bool:
    """True if ``job`` is finished with this status and outcome; raise if it is finished
    otherwise or not held by the claim; False if the report may be stored."""
    if job.status in (S.DONE, S.FAILED):
        if job.status == status and job.outcome == outcome:
            return True
        raise _conflict(
            job,
            f"The job is {job.status} already with another outcome; an outcome is final.",
            "outcome_conflict",
        )
    _check_holder(job, claim_id, reporting="reporting its outcome")
    return False


def _lost(job: RobotJob) -> RobotJobConflict:
    return _conflict(job, "Another claim holds the job now (the lease ran out).", "lease_lost")


# --- the platform's side ---------------------------------------------------------------------


def job_cancel(*, job: RobotJob, now: datetime | None = None) -> bool:
    """Cancel a job that is not finished; True if this call cancelled it. A robot holding
    it learns so at its next report (a 409 with code ``cancelled``)."""
    now = now or timezone.now()
    changed = RobotJob.objects.filter(pk=job.pk, status__in=(S.PENDING, *RobotJob.ACTIVE)).update(
        status=S.CANCELLED, finished_at=now, lease_until=None
    )
    return bool(changed)


def jobs_requeue_expired(
    *, now: datetime | None = None, client: RobotClient | None = None
) -> dict[str, int]:
    """Jobs whose lease ran out: back to ``pending`` (claim, lease and progress cleared),
    or ``failed`` once claimed ``ROBOT_JOB_MAX_ATTEMPTS`` times. Returns the counts
    ``{"pending": n, "failed": m}``; running it again at once changes nothing."""
    now = now or timezone.now()
    expired = RobotJob.objects.filter(status__in=RobotJob.ACTIVE, lease_until__lt=now)
    if client is not None:
        expired = expired.filter(client=client)
    most = int(settings.ROBOT_JOB_MAX_ATTEMPTS)
    failed = expired.filter(attempts__gte=most).update(
        status=S.FAILED,
        finished_at=now,
        lease_until=None,
        outcome={
            "error": "lease_expired",
            "detail": f"The lease ran out on each of {most} claims.",
        },
    )
    pending = expired.filter(attempts__lt=most).update(
        status=S.PENDING,
        claim_id="",
        claimed_by=None,
        lease_seconds=None,
        lease_until=None,
        claimed_at=None,
        started_at=None,
        progress={},
    )
    return {"pending": pending, "failed": failed}


def jobs_dispatch_fired(*, now: datetime | None = None, lookback: timedelta | None = None) -> int:
    """Create the jobs of triggers fired in the last ``lookback`` (default
    :data:`TRIGGER_LOOKBACK`) whose job does not exist yet (an enqueue after the commit
    was lost). One query for the existing keys; returns how many jobs were created.
    Triggers of robots that were deactivated meanwhile are skipped."""
    now = now or timezone.now()
    since = now - (lookback or TRIGGER_LOOKBACK)
    triggers = [t for source in trigger_sources().values() for t in source(since)]
    if not triggers:
        return 0
    existing = set(
        RobotJob.objects.filter(key__in={t.key for t in triggers}).values_list("client_id", "key")
    )
    missing = [t for t in triggers if (t.client_id, t.key) not in existing]
    clients = RobotClient.objects.filter(
        pk__in={t.client_id for t in missing}, is_active=True
    ).in_bulk()
    created = 0
    for trigger in missing:
        client = clients.get(trigger.client_id)
        if client is None:
            continue
        _, made = job_create(
            client=client,
            kind=trigger.kind,
            key=trigger.key,
            payload=trigger.payload,
            source=trigger.source,
        )
        created += made
    return created
