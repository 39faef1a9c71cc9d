"""What the label system tells robot clients: the ``label.accepted`` webhook.

The delivery is created by ``match_record`` inside its transaction, with the label
locked, so it exists exactly when the acceptance does (see ``crowdplatform.webhooks``).
"""

from __future__ import annotations

from crowdplatform.core import http
from crowdplatform.labels.models import Label
from crowdplatform.webhooks.models import WebhookDelivery
from crowdplatform.webhooks.services import delivery_create

EVENT_ACCEPTED = "label.accepted"

#: A ``callback_url`` the platform will not POST to; the message says why.
CallbackUrlRejected = http.UrlRejected


def callback_url_check(url: str) -> None:
    """Refuse callback URLs the platform must not POST to (non-http(s), private hosts)."""
    http.url_check(url, field="callback_url")


def label_result(label: Label) -> dict:
    """The result of a label as the webhook reports it (counts by attribute name)."""
    from crowdplatform.labels.selectors import label_counts, label_wilson_95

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


def label_subject(label: Label | int) -> str:
    return f"label:{label if isinstance(label, int) else label.pk}"


def delivery_for_acceptance(*, label: Label) -> WebhookDelivery | None:
    """Create (once) the ``label.accepted`` delivery; None without a ``callback_url``."""
    if not label.callback_url:
        return None
    return delivery_create(
        client=label.owner,
        event=EVENT_ACCEPTED,
        subject=label_subject(label),
        url=label.callback_url,
        data={"label": label_result(label)},
    )
