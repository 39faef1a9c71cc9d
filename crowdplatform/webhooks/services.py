"""Webhook deliveries: created with the change that causes them, delivered at least once.

Protocol for receivers: ``docs/protocols/webhooks.md``. In short, ``POST <url>`` with a
JSON body ``{"event", "delivery_id", ...the event's fields}`` signed per Standard Webhooks
(:mod:`crowdplatform.webhooks.signing`); the same ``webhook-id`` on every retry.

* :func:`delivery_create` is called inside the transaction of the change (a label
  accepted, a campaign finished, ...). The row is the outbox entry: it exists exactly
  when the change does. There is one delivery per subject and event. The Celery task is
  enqueued after commit; if that enqueue is lost, :func:`deliveries_sweep` (beat)
  enqueues it again.
* :func:`delivery_attempt` claims the row with a conditional UPDATE (a lease of
  ``WEBHOOK_TIMEOUT + LEASE_MARGIN_SECONDS``; the attempt is counted here, before the
  POST), then POSTs **outside any transaction or row lock**, then records the outcome with
  a conditional UPDATE. Two workers never POST one delivery at once; a worker killed
  mid-POST leaves a lease that runs out, and the sweeper sends it again. The lease names
  the task that took it (``claim_token``, the Celery task id, which a retry keeps): when
  recording the outcome fails with a database error, the task's retry takes its own lease
  back at once instead of waiting for it to run out.

Retries: network errors, timeouts, 5xx, 408, 425 and 429 are retried with exponential
backoff by the task (up to ``WEBHOOK_MAX_RETRIES``); after the last one the delivery is
``failed``. Other 4xx and 3xx answers fail at once (redirects are not followed).
"""

from __future__ import annotations

import json
import logging
from datetime import timedelta
from typing import Any

import requests
from django.conf import settings
from django.db import transaction
from django.db.models import F, Q
from django.utils import timezone

from crowdplatform.accounts.models import RobotClient
from crowdplatform.celery import app as celery_app
from crowdplatform.core import http
from crowdplatform.webhooks import signing
from crowdplatform.webhooks.models import WebhookDelivery

logger = logging.getLogger(__name__)

RETRYABLE_STATUS = {408, 425, 429}
ERROR_LIMIT = 500
#: Seconds a lease lasts beyond the POST's own timeout (the two UPDATEs around it). A
#: lease that runs out while its worker is merely slow costs a duplicate, never a loss.
LEASE_MARGIN_SECONDS = 10.0

#: Every event the platform sends, and what its ``data`` holds.
EVENTS: dict[str, str] = {
    "label.accepted": "A label request reached its thresholds: the label with its counts.",
    "campaign.finished": "A campaign finished: its id, title, kind and progress.",
    "assignment.submitted": "A worker submitted an assignment of the client's campaign.",
    "goal_model.trained": "A goal-model version finished training (ready or failed).",
    "robot_job.created": "A robot job was created for the client: its id, kind, key and payload.",
    "pipeline.finished": "An outline -> group pipeline finished: its id, campaigns and clusters.",
}


class WebhookTransientError(Exception):
    """A failed attempt worth retrying (raised by :func:`delivery_attempt`)."""


def _deliver_task():
    """The deliver task by name (tasks import this module, not the other way round)."""
    return celery_app.signature("webhooks.deliver")


def _lease() -> timedelta:
    return timedelta(seconds=float(settings.WEBHOOK_TIMEOUT) + LEASE_MARGIN_SECONDS)


def delivery_create(
    *, client: RobotClient | None, event: str, subject: str, url: str, data: dict[str, Any]
) -> WebhookDelivery:
    """Create (once per subject and event) a delivery and enqueue it after commit."""
    if event not in EVENTS:
        raise ValueError(f"Unknown webhook event {event!r}.")
    delivery, created = WebhookDelivery.objects.get_or_create(
        subject=subject, event=event, defaults={"url": url, "body": "", "client": client}
    )
    if created:
        body = {**data, "event": event, "delivery_id": str(delivery.delivery_id)}
        delivery.body = json.dumps(body, separators=(",", ":"), sort_keys=True)
        delivery.save(update_fields=["body"])
        delivery_enqueue(delivery_id=delivery.pk)
    return delivery


def delivery_enqueue(*, delivery_id: int) -> None:
    """Enqueue the deliver task after commit; a lost enqueue is recovered by the sweeper."""
    transaction.on_commit(lambda: _deliver_task().delay(delivery_id), robust=True)


def delivery_retry(*, delivery: WebhookDelivery) -> None:
    """Send a delivery again (admin action): back to pending, enqueued after commit."""
    WebhookDelivery.objects.filter(pk=delivery.pk).exclude(
        status=WebhookDelivery.Status.DELIVERED
    ).update(status=WebhookDelivery.Status.PENDING, claimed_until=None, claim_token="")
    delivery_enqueue(delivery_id=delivery.pk)


def deliveries_sweep(*, now=None, older_than: float | None = None) -> int:
    """Enqueue every pending delivery whose enqueue or attempt may have been lost.

    A delivery counts as lost when it is pending, not leased (or its lease ran out), and
    was created or last attempted more than ``older_than`` seconds ago (default
    ``WEBHOOK_SWEEP_SECONDS``). Returns how many were enqueued.
    """
    now = now or timezone.now()
    age = timedelta(
        seconds=older_than if older_than is not None else settings.WEBHOOK_SWEEP_SECONDS
    )
    due = (
        WebhookDelivery.objects.filter(status=WebhookDelivery.Status.PENDING)
        .filter(Q(claimed_until__isnull=True) | Q(claimed_until__lt=now))
        .filter(
            Q(last_attempt_at__isnull=True, created_at__lt=now - age)
            | Q(last_attempt_at__lt=now - age)
        )
        .values_list("pk", flat=True)[:1000]
    )
    task = _deliver_task()
    count = 0
    for pk in due:
        task.delay(pk)
        count += 1
    return count


def _claim(delivery_id: int, token: str) -> WebhookDelivery | None:
    """Take the lease on a pending delivery (one conditional UPDATE); None if not ours.

    The lease is free when there is none, when it ran out, or when ``token`` (non-empty)
    took it: the same task, retried after a database error, takes its lease back.
    """
    now = timezone.now()
    free = Q(claimed_until__isnull=True) | Q(claimed_until__lt=now)
    if token:
        free |= Q(claim_token=token)
    claimed = (
        WebhookDelivery.objects.filter(pk=delivery_id, status=WebhookDelivery.Status.PENDING)
        .filter(free)
        .update(
            claimed_until=now + _lease(),
            claim_token=token[:64],
            attempts=F("attempts") + 1,
            last_attempt_at=now,
        )
    )
    if not claimed:
        return None
    return WebhookDelivery.objects.select_related("client").get(pk=delivery_id)


def _post(delivery: WebhookDelivery) -> tuple[str, int | None, str]:
    """One HTTP attempt: ``(outcome, status_code, error)``, outcome delivered|retry|fail."""
    try:
        http.url_check(delivery.url)
    except http.UrlRejected as exc:
        return "fail", None, str(exc)
    secret = delivery.client.webhook_secret if delivery.client is not None else ""
    body = delivery.body.encode("utf-8")
    headers = signing.headers_for(
        secret=secret,
        delivery_id=str(delivery.delivery_id),
        event=delivery.event,
        body=body,
        now=timezone.now(),
    )
    try:
        response = http.post(delivery.url, body, headers, timeout=float(settings.WEBHOOK_TIMEOUT))
    except http.PrivatePeerRefused as exc:
        return "fail", None, str(exc)
    except requests.RequestException as exc:
        return "retry", None, f"{type(exc).__name__}: {exc}"
    code = response.status_code
    if 200 <= code < 300:
        return "delivered", code, ""
    reason = f"HTTP {code}: {(response.text or '')[:200]}"
    if code >= 500 or code in RETRYABLE_STATUS:
        return "retry", code, reason
    return "fail", code, reason


def delivery_attempt(*, delivery_id: int, final: bool = False, token: str = "") -> str:
    """Try to deliver once; return the delivery's status afterwards.

    Idempotent: a delivered or failed delivery is not sent again, and one leased by
    another worker is left to it. No transaction or row lock is held during the POST.
    ``token`` names the caller's lease (the Celery task id; see :func:`_claim`).

    Raises
    ------
    WebhookTransientError
        When the attempt failed in a retryable way and ``final`` is false (the Celery task
        retries with backoff); with ``final`` the delivery becomes ``failed`` instead.
    """
    delivery = _claim(delivery_id, token)
    if delivery is None:
        current = WebhookDelivery.objects.filter(pk=delivery_id).values_list("status", flat=True)
        return next(iter(current), "missing")
    outcome, code, error = _post(delivery)
    status = WebhookDelivery.Status.PENDING
    if outcome == "delivered":
        status = WebhookDelivery.Status.DELIVERED
    elif outcome == "fail" or final:
        status = WebhookDelivery.Status.FAILED
    now = timezone.now()
    WebhookDelivery.objects.filter(pk=delivery_id, status=WebhookDelivery.Status.PENDING).update(
        status=status,
        last_status_code=code,
        last_error=error[:ERROR_LIMIT],
        delivered_at=now if status == WebhookDelivery.Status.DELIVERED else None,
        claimed_until=None,
        claim_token="",
    )
    if status == WebhookDelivery.Status.FAILED:
        logger.warning("webhook %s failed: %s", delivery.delivery_id, error)
    if status == WebhookDelivery.Status.PENDING:
        raise WebhookTransientError(error)
    return status
