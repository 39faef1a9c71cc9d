"""Webhooks: a label request's result POSTed to its ``callback_url`` when it is accepted.

Protocol (what a robot client's receiver sees)
----------------------------------------------
``POST <callback_url>`` with ``Content-Type: application/json`` and the headers

* ``X-Crowdplatform-Event: label.accepted``
* ``X-Crowdplatform-Delivery: <uuid>`` -- the same on every retry of one delivery, so a
  receiver that saw it already can ignore the repeat (delivery is *at least once*);
* ``X-Crowdplatform-Signature: sha256=<hex>`` -- HMAC-SHA256 of the exact body bytes
  under the robot client's ``webhook_secret`` (admin → Robot clients). Verify it with
  :func:`signature_verify` (constant-time comparison) before trusting the body.

The body is fixed when the label is accepted and stored on the
:class:`~tilegame.models.WebhookDelivery`, so every retry sends identical bytes. There is
one delivery per label and event (``UniqueConstraint(label, event)``).

Retries: network errors, timeouts, 5xx, 408, 425 and 429 are retried by the Celery task
with exponential backoff (``tilegame.tasks.webhook_deliver``: up to 8 retries, at most an
hour apart); after the last one the delivery is ``failed``. Other 4xx and 3xx answers
fail at once (redirects are not followed). The admin has a *Retry* action.

Target hosts: ``callback_url`` must be ``http`` or ``https``. Unless
``TILEGAME_WEBHOOK_ALLOW_PRIVATE`` is true (the default outside production), the host must
resolve only to public (globally routable) addresses, checked when the request is
created and again before every attempt -- so a robot client cannot make the server
POST into its private network. The address actually connected to is checked too, after
the connection is made and before anything is sent: a name that resolves to a public
address for the check and to a private one a moment later (DNS rebinding) gets nothing.
In that mode deliveries ignore ``HTTP(S)_PROXY`` from the environment (a proxy would
connect on the platform's behalf, out of reach of the check).
"""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import json
import logging
import socket
from urllib.parse import urlsplit

import requests
import requests.adapters
import urllib3
import urllib3.connection
from django.conf import settings
from django.db import transaction
from django.utils import timezone

from .models import Label, WebhookDelivery

logger = logging.getLogger(__name__)

EVENT_HEADER = "X-Crowdplatform-Event"
DELIVERY_HEADER = "X-Crowdplatform-Delivery"
SIGNATURE_HEADER = "X-Crowdplatform-Signature"
RETRYABLE_STATUS = {408, 425, 429}
ERROR_LIMIT = 500


class WebhookTransientError(Exception):
    """A failed attempt worth retrying (raised by :func:`delivery_attempt`)."""


class CallbackUrlRejected(ValueError):
    """A ``callback_url`` the platform will not POST to; the message says why."""


class PrivatePeerRefused(Exception):
    """The connection reached a non-public address (raised before anything is sent).

    Not an ``OSError``, so neither urllib3 nor requests wraps or retries it.
    """


def _peer_check(sock: socket.socket) -> None:
    address = ipaddress.ip_address(sock.getpeername()[0].split("%")[0])
    if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
        address = address.ipv4_mapped
    if not address.is_global:
        raise PrivatePeerRefused(f"callback_url's host connected to a private address ({address}).")


class _PublicHTTPConnection(urllib3.connection.HTTPConnection):
    def _new_conn(self) -> socket.socket:
        sock = super()._new_conn()
        try:
            _peer_check(sock)
        except PrivatePeerRefused:
            sock.close()
            raise
        return sock


class _PublicHTTPSConnection(urllib3.connection.HTTPSConnection):
    def _new_conn(self) -> socket.socket:
        sock = super()._new_conn()
        try:
            _peer_check(sock)
        except PrivatePeerRefused:
            sock.close()
            raise
        return sock


class _PublicHTTPPool(urllib3.HTTPConnectionPool):
    ConnectionCls = _PublicHTTPConnection


class _PublicHTTPSPool(urllib3.HTTPSConnectionPool):
    ConnectionCls = _PublicHTTPSConnection


class _PublicOnlyAdapter(requests.adapters.HTTPAdapter):
    """Connects only to public addresses (see the module docstring)."""

    def init_poolmanager(self, *args, **kwargs) -> None:
        super().init_poolmanager(*args, **kwargs)
        self.poolmanager.pool_classes_by_scheme = {
            "http": _PublicHTTPPool,
            "https": _PublicHTTPSPool,
        }


def _send(url: str, body: bytes, headers: dict[str, str]) -> requests.Response:
    """POST once, without redirects; only to public addresses unless private ones are allowed."""
    with requests.Session() as session:
        if not allow_private_hosts():
            session.trust_env = False
            adapter = _PublicOnlyAdapter()
            session.mount("http://", adapter)
            session.mount("https://", adapter)
        return session.post(
            url, data=body, headers=headers, timeout=timeout_seconds(), allow_redirects=False
        )


def timeout_seconds() -> float:
    return float(getattr(settings, "TILEGAME_WEBHOOK_TIMEOUT", 10.0))


def allow_private_hosts() -> bool:
    return bool(getattr(settings, "TILEGAME_WEBHOOK_ALLOW_PRIVATE", not settings.PRODUCTION))


def signature(secret: str, body: bytes) -> str:
    """The signature header value: ``sha256=`` + hex HMAC-SHA256 of ``body`` under ``secret``."""
    digest = hmac.new(secret.encode("utf-8"), body, hashlib.sha256).hexdigest()
    return f"sha256={digest}"


def signature_verify(secret: str, body: bytes, header: str) -> bool:
    """Whether ``header`` is the right signature of ``body`` (for receivers; constant time)."""
    return hmac.compare_digest(signature(secret, body), header or "")


def callback_url_check(url: str) -> None:
    """Refuse URLs the platform must not POST to (see the module docstring).

    Raises
    ------
    CallbackUrlRejected
    """
    parts = urlsplit(url)
    if parts.scheme not in {"http", "https"}:
        raise CallbackUrlRejected("callback_url must be an http or https URL.")
    host = parts.hostname
    if not host:
        raise CallbackUrlRejected("callback_url has no host.")
    if allow_private_hosts():
        return
    try:
        port = parts.port or (443 if parts.scheme == "https" else 80)
        infos = socket.getaddrinfo(host, port, proto=socket.IPPROTO_TCP)
    except (OSError, ValueError) as exc:
        raise CallbackUrlRejected(f"callback_url's host does not resolve ({host}).") from exc
    for info in infos:
        address = ipaddress.ip_address(info[4][0].split("%")[0])
        if not address.is_global:
            raise CallbackUrlRejected("callback_url must point to a public host.")


def label_result(label: Label) -> dict:
    """The result of a label as the webhook reports it (counts by attribute name)."""
    from .selectors import label_counts, label_wilson_95

    counts = label_counts(label)
    return {
        "id": label.pk,
        "status": label.status,
        "attribute_group": label.group.name,
        "attribute": label.attribute.name if label.attribute_id else None,
        "confidence": label.confidence,
        "matches": label.matches,
        "counts": counts,
        "wilson_95": label_wilson_95(label, counts),
        "min_matches": label.min_matches,
        "accept_confidence": float(label.accept_confidence),
        "image_id": label.image_id,
        "bbox": label.bbox,
        "accepted_at": label.accepted_at.isoformat() if label.accepted_at else None,
    }


def delivery_for_acceptance(*, label: Label) -> WebhookDelivery | None:
    """Create (once) the ``label.accepted`` delivery and enqueue it after commit.

    Called by ``match_record`` inside its transaction, with the label locked. Returns
    ``None`` when the label has no ``callback_url``.
    """
    if not label.callback_url:
        return None
    delivery, created = WebhookDelivery.objects.get_or_create(
        label=label,
        event=WebhookDelivery.EVENT_ACCEPTED,
        defaults={"url": label.callback_url, "body": ""},
    )
    if created:
        body = {
            "event": delivery.event,
            "delivery_id": str(delivery.delivery_id),
            "label": label_result(label),
        }
        delivery.body = json.dumps(body, separators=(",", ":"), sort_keys=True)
        delivery.save(update_fields=["body"])
        delivery_enqueue(delivery_id=delivery.pk)
    return delivery


def delivery_enqueue(*, delivery_id: int) -> None:
    from .tasks import webhook_deliver

    transaction.on_commit(lambda: webhook_deliver.delay(delivery_id), robust=True)


def delivery_retry(*, delivery: WebhookDelivery) -> None:
    """Send a delivery again (admin action): back to pending, enqueued after commit."""
    WebhookDelivery.objects.filter(pk=delivery.pk).exclude(
        status=WebhookDelivery.Status.DELIVERED
    ).update(status=WebhookDelivery.Status.PENDING)
    delivery_enqueue(delivery_id=delivery.pk)


def _post(delivery: WebhookDelivery) -> tuple[str, int | None, str]:
    """One HTTP attempt: ``(outcome, status_code, error)``, outcome delivered|retry|fail."""
    try:
        callback_url_check(delivery.url)
    except CallbackUrlRejected as exc:
        return "fail", None, str(exc)
    owner = delivery.label.owner
    secret = owner.webhook_secret if owner is not None else ""
    body = delivery.body.encode("utf-8")
    headers = {
        "Content-Type": "application/json",
        "User-Agent": "crowdplatform-webhook/1",
        EVENT_HEADER: delivery.event,
        DELIVERY_HEADER: str(delivery.delivery_id),
        SIGNATURE_HEADER: signature(secret, body),
    }
    try:
        response = _send(delivery.url, body, headers)
    except PrivatePeerRefused as exc:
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


def delivery_attempt(*, delivery_id: int, final: bool = False) -> str:
    """Try to deliver once; return the delivery's status afterwards.

    Idempotent: a delivered (or failed) delivery is not sent again. The row is locked
    while the attempt runs, so two workers never POST the same delivery at once.

    Raises
    ------
    WebhookTransientError
        When the attempt failed in a retryable way and ``final`` is false (the Celery task
        retries with backoff); with ``final`` the delivery becomes ``failed`` instead.
    """
    with transaction.atomic():
        delivery = (
            WebhookDelivery.objects.select_for_update(of=("self",))
            .select_related("label", "label__owner")
            .filter(pk=delivery_id)
            .first()
        )
        if delivery is None or delivery.status != WebhookDelivery.Status.PENDING:
            return delivery.status if delivery is not None else "missing"
        outcome, code, error = _post(delivery)
        delivery.attempts += 1  # the row is locked: no lost update
        delivery.last_attempt_at = timezone.now()
        delivery.last_status_code = code
        delivery.last_error = error[:ERROR_LIMIT]
        if outcome == "delivered":
            delivery.status = WebhookDelivery.Status.DELIVERED
            delivery.delivered_at = delivery.last_attempt_at
        elif outcome == "fail" or final:
            delivery.status = WebhookDelivery.Status.FAILED
        delivery.save(
            update_fields=[
                "attempts",
                "last_attempt_at",
                "last_status_code",
                "last_error",
                "status",
                "delivered_at",
            ]
        )
    if delivery.status == WebhookDelivery.Status.FAILED:
        logger.warning("webhook %s failed: %s", delivery.delivery_id, error)
    if delivery.status == WebhookDelivery.Status.PENDING:
        raise WebhookTransientError(error)
    return delivery.status
