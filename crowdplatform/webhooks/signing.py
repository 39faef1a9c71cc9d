"""Signing webhook bodies: the Standard Webhooks scheme, and the legacy header.

Standard Webhooks (https://www.standardwebhooks.com): three headers,

* ``webhook-id`` -- the delivery's id, the same on every retry (dedupe on it);
* ``webhook-timestamp`` -- seconds since the epoch when this attempt was signed;
* ``webhook-signature`` -- ``v1,<base64 HMAC-SHA256 of "<id>.<timestamp>.<body>">``.

The key is the robot client's webhook secret, used as its UTF-8 bytes (in the
``standardwebhooks`` library: ``Webhook(secret.encode())``). The legacy header
``X-Crowdplatform-Signature: sha256=<hex HMAC-SHA256 of the body>`` is still sent for one
release so receivers written against it keep working.
"""

from __future__ import annotations

import hashlib
import hmac
from datetime import datetime

from standardwebhooks.webhooks import Webhook

EVENT_HEADER = "X-Crowdplatform-Event"
DELIVERY_HEADER = "X-Crowdplatform-Delivery"
LEGACY_SIGNATURE_HEADER = "X-Crowdplatform-Signature"


def legacy_signature(secret: str, body: bytes) -> str:
    """``sha256=`` + hex HMAC-SHA256 of ``body`` under ``secret`` (the pre-1.0 header)."""
    digest = hmac.new(secret.encode("utf-8"), body, hashlib.sha256).hexdigest()
    return f"sha256={digest}"


def legacy_signature_verify(secret: str, body: bytes, header: str) -> bool:
    """Whether ``header`` is the legacy signature of ``body`` (constant time)."""
    return hmac.compare_digest(legacy_signature(secret, body), header or "")


def headers_for(
    *, secret: str, delivery_id: str, event: str, body: bytes, now: datetime
) -> dict[str, str]:
    """Every header of one attempt: Standard Webhooks, the legacy ones, content type."""
    signer = Webhook(secret.encode("utf-8") or b"\0")
    return {
        "Content-Type": "application/json",
        "User-Agent": "crowdplatform-webhook/1",
        "webhook-id": delivery_id,
        "webhook-timestamp": str(int(now.timestamp())),
        "webhook-signature": signer.sign(delivery_id, now, body),
        EVENT_HEADER: event,
        DELIVERY_HEADER: delivery_id,
        LEGACY_SIGNATURE_HEADER: legacy_signature(secret, body),
    }
