"""What the label system tells robot clients when a label is accepted: the
``label.accepted`` webhook and the robot job of the request's ``on_accept_job``.

:func:`on_accepted` is called by ``match_record`` and ``matches_record`` inside their
transaction, with the label locked (once per acceptance):

* the webhook delivery is created there, so it exists exactly when the acceptance does
  (see ``crowdplatform.webhooks``);
* the robot job is dispatched after the commit by enqueuing ``jobs.create`` by name (the
  labels may not import ``robots.jobs``), keyed ``label:<id>:accepted`` so a trigger that
  fires twice makes one job. It costs no query in the transaction: everything the job
  needs is on the label row the caller already holds.
"""

from __future__ import annotations

from datetime import datetime

from django.db import transaction

from crowdplatform.celery import app as celery_app
from crowdplatform.core import http
from crowdplatform.core.jobspec import JobTrigger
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


def job_key(label: Label | int) -> str:
    """The idempotency key of the job a label's acceptance dispatches."""
    return f"{label_subject(label)}:accepted"


def acceptance_trigger(label: Label) -> JobTrigger | None:
    """The job the label's acceptance asks for (None: no ``on_accept_job``).

    Its payload is the request's payload plus ``"label": {"id", "attribute",
    "confidence", "matches", "bbox", "image_id"}`` as accepted.
    """
    spec = label.on_accept_job
    if not spec or not label.owner_id:
        return None
    payload = dict(spec.get("payload") or {})
    payload["label"] = {
        "id": label.pk,
        "attribute": label.attribute.name if label.attribute_id else None,
        "confidence": label.confidence,
        "matches": label.matches,
        "bbox": label.bbox,
        "image_id": label.image_id,
    }
    return JobTrigger(
        client_id=label.owner_id,
        kind=spec["kind"],
        key=job_key(label),
        payload=payload,
        source=label_subject(label),
    )


def job_for_acceptance(*, label: Label) -> JobTrigger | None:
    """Enqueue, after the commit, the ``jobs.create`` of the label's ``on_accept_job``
    (a failed enqueue is logged, never raised into the request that accepted the label:
    the beat task ``jobs.dispatch_fired`` recovers it). Returns the trigger, or None."""
    trigger = acceptance_trigger(label)
    if trigger is None:
        return None
    kwargs = trigger.task_kwargs()
    transaction.on_commit(lambda: celery_app.signature("jobs.create").delay(**kwargs), robust=True)
    return trigger


def accepted_triggers(since: datetime) -> list[JobTrigger]:
    """Every job asked for by a label accepted since ``since`` (the trigger source the
    sweep ``jobs.dispatch_fired`` reads)."""
    labels = (
        Label.objects.filter(
            status=Label.Status.ACCEPTED,
            accepted_at__gte=since,
            on_accept_job__isnull=False,
            owner__isnull=False,
        )
        .select_related("attribute")
        .order_by("-accepted_at", "-id")[:5000]
    )
    return [t for t in (acceptance_trigger(label) for label in labels) if t is not None]


def on_accepted(*, label: Label) -> None:
    """Everything an acceptance tells the robot: the webhook and the job."""
    delivery_for_acceptance(label=label)
    job_for_acceptance(label=label)
