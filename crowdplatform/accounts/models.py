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


class WorkerSkill(models.Model):
    """One person's skill, for every kind of answer they give (game matches, HITs).

    Refreshed by the beat task ``tilegame.player_skills_refresh`` (Dawid–Skene over game
    matches with honeypots clamped as known truths; honeypot counts) and
    ``hits.worker_gold_refresh`` (gold HIT accuracy). ``reliability`` is the one number
    the label acceptance path reads (seed 002 §II-C: a worker's probability of a right
    answer): the Beta(1, 1) posterior mean of right known answers (honeypots and gold),
    moved towards the Dawid–Skene accuracy when that rests on enough matches.
    """

    user = models.OneToOneField(
        settings.AUTH_USER_MODEL, on_delete=models.CASCADE, primary_key=True, related_name="skill"
    )
    reliability = models.FloatField(default=0.5)
    honeypots_seen = models.PositiveIntegerField(default=0)
    honeypots_correct = models.PositiveIntegerField(default=0)
    gold_seen = models.PositiveIntegerField(default=0)
    gold_correct = models.PositiveIntegerField(default=0)
    game_answers = models.PositiveIntegerField(
        default=0, help_text="Game matches behind the Dawid–Skene estimate."
    )
    game_accuracy = models.FloatField(
        null=True, blank=True, help_text="Dawid–Skene accuracy over game matches."
    )
    confusion = models.JSONField(
        default=dict,
        blank=True,
        help_text="Per attribute group id: its attribute names and the confusion matrix.",
    )
    refreshed_at = models.DateTimeField(null=True, blank=True)

    class Meta:
        constraints = [
            models.CheckConstraint(
                condition=Q(reliability__gte=0, reliability__lte=1),
                name="accounts_skill_reliability_range",
            ),
            models.CheckConstraint(
                condition=Q(honeypots_correct__lte=models.F("honeypots_seen"))
                & Q(gold_correct__lte=models.F("gold_seen")),
                name="accounts_skill_correct_lte_seen",
            ),
        ]

    def __str__(self) -> str:
        return f"{self.user}: reliability {self.reliability:.2f}"

    @property
    def known_seen(self) -> int:
        return self.honeypots_seen + self.gold_seen

    @property
    def known_correct(self) -> int:
        return self.honeypots_correct + self.gold_correct
