"""Webhook deliveries: an outbox row per event and subject, POSTed by a Celery task.

A delivery is written in the same transaction as the change that caused it (a label
accepted, a campaign finished, a goal model trained), so it exists exactly when the
change does. The task claims it with a conditional UPDATE (a lease), POSTs outside any
transaction or row lock, and records the outcome with another conditional UPDATE.
"""

from __future__ import annotations

import uuid

from django.db import models
from django.db.models import Q

from crowdplatform.accounts.models import RobotClient


class WebhookDelivery(models.Model):
    """One event POSTed to a robot client's URL: one per subject and event."""

    class Status(models.TextChoices):
        PENDING = "pending", "pending"
        DELIVERED = "delivered", "delivered"
        FAILED = "failed", "failed"

    delivery_id = models.UUIDField(default=uuid.uuid4, unique=True, editable=False)
    client = models.ForeignKey(
        RobotClient,
        null=True,
        blank=True,
        on_delete=models.CASCADE,
        related_name="webhook_deliveries",
        help_text="Whose secret signs it and who may see it.",
    )
    event = models.CharField(max_length=48)
    subject = models.CharField(
        max_length=64, help_text="What the event is about, e.g. 'label:12' or 'campaign:3'."
    )
    url = models.URLField(max_length=500)
    body = models.TextField(help_text="The exact JSON bytes (UTF-8) that are signed and sent.")
    status = models.CharField(max_length=16, choices=Status.choices, default=Status.PENDING)
    attempts = models.PositiveIntegerField(default=0)
    last_status_code = models.PositiveIntegerField(null=True, blank=True)
    last_error = models.TextField(blank=True)
    created_at = models.DateTimeField(auto_now_add=True)
    claimed_until = models.DateTimeField(
        null=True, blank=True, help_text="A worker is attempting it until then (lease)."
    )
    claim_token = models.CharField(
        max_length=64,
        blank=True,
        default="",
        help_text="Which task holds the lease (its Celery id): its own retry may take it back.",
    )
    last_attempt_at = models.DateTimeField(null=True, blank=True)
    delivered_at = models.DateTimeField(null=True, blank=True)

    class Meta:
        ordering = ["-created_at", "-id"]
        verbose_name_plural = "webhook deliveries"
        indexes = [models.Index(fields=["status", "created_at"], name="webhooks_pending_idx")]
        constraints = [
            models.UniqueConstraint(fields=["subject", "event"], name="webhooks_delivery_once"),
            models.CheckConstraint(
                condition=~Q(status="delivered") | Q(delivered_at__isnull=False),
                name="webhooks_delivered_has_time",
            ),
        ]

    def __str__(self) -> str:
        return f"{self.event} for {self.subject} ({self.status})"
