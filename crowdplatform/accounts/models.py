"""Users and roles: worker profiles, robot clients and their API tokens."""

from __future__ import annotations

import hashlib
import secrets

from django.conf import settings
from django.db import models
from django.db.models import Q


def hash_token(raw: str) -> str:
    """Tokens are 256-bit random strings, so one SHA-256 pass is a safe digest to store."""
    return hashlib.sha256(raw.encode("utf-8")).hexdigest()


def new_webhook_secret() -> str:
    return secrets.token_urlsafe(32)


class WorkerProfile(models.Model):
    """What the platform knows of a person beyond Django's User."""

    user = models.OneToOneField(
        settings.AUTH_USER_MODEL, on_delete=models.CASCADE, related_name="profile"
    )
    display_name = models.CharField(max_length=80, blank=True)
    created_at = models.DateTimeField(auto_now_add=True)

    def __str__(self) -> str:
        return self.display_name or self.user.get_username()

    @property
    def name(self) -> str:
        return self.display_name or self.user.get_username()


class RobotClient(models.Model):
    """A program that posts work over REST. It sees only its own objects."""

    name = models.CharField(max_length=100, unique=True)
    owner = models.ForeignKey(
        settings.AUTH_USER_MODEL, on_delete=models.PROTECT, related_name="robot_clients"
    )
    verified = models.BooleanField(
        default=False,
        help_text="Verified clients may create their own attribute groups and ground truth.",
    )
    webhook_secret = models.CharField(
        max_length=64,
        default=new_webhook_secret,
        help_text="Webhook bodies are signed with HMAC-SHA256 under this secret.",
    )
    webhook_url = models.URLField(
        max_length=500,
        blank=True,
        help_text="Where events not tied to a label's callback_url are POSTed "
        "(goal model trained, campaign events); empty: none are sent.",
    )
    is_active = models.BooleanField(default=True)
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["name"]

    def __str__(self) -> str:
        return self.name


class RobotToken(models.Model):
    """An API token of a robot client. Only its SHA-256 digest is stored."""

    client = models.ForeignKey(RobotClient, on_delete=models.CASCADE, related_name="tokens")
    key_hash = models.CharField(max_length=64, unique=True, editable=False)
    prefix = models.CharField(
        max_length=8, editable=False, help_text="First characters, to tell tokens apart."
    )
    label = models.CharField(max_length=100, blank=True)
    created_at = models.DateTimeField(auto_now_add=True)
    last_used_at = models.DateTimeField(null=True, blank=True, editable=False)
    revoked_at = models.DateTimeField(null=True, blank=True)

    class Meta:
        ordering = ["-created_at"]
        indexes = [
            models.Index(
                fields=["client"], condition=Q(revoked_at__isnull=True), name="active_token_idx"
            )
        ]

    def __str__(self) -> str:
        return f"{self.client.name}: {self.prefix}…"

    @property
    def is_active(self) -> bool:
        return self.revoked_at is None
