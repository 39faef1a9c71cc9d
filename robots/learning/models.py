"""Learned models of the robots app: versioned goal models (seed 000, issue 6).

A :class:`GoalModelVersion` is one training run of :class:`robots.imitation.goal_model.GoalModel`
on approved build answers (or, for the demo, on synthetic demonstrations). Rows are created
in status ``training`` and become ``ready`` (parameters stored) or ``failed`` (error
stored). The serving model is always the newest ``ready`` version, so the previous one keeps
serving until a new one has been stored.
"""

from __future__ import annotations

from django.conf import settings
from django.db import models
from django.db.models import Q

#: Columns too large to load with every row (lists, the admin, the API).
LARGE_FIELDS = ("parameters", "candidate_pool")


class GoalModelVersionManager(models.Manager):
    """Every query leaves the large columns out unless it asks for them by name."""

    def get_queryset(self) -> models.QuerySet:
        return super().get_queryset().defer(*LARGE_FIELDS)


class GoalModelVersion(models.Model):
    class Status(models.TextChoices):
        TRAINING = "training", "training"
        READY = "ready", "ready"
        FAILED = "failed", "failed"

    class Source(models.TextChoices):
        APPROVED = "approved", "approved build answers"
        SYNTHETIC = "synthetic", "synthetic demonstrations"

    version = models.PositiveIntegerField(unique=True)
    status = models.CharField(max_length=10, choices=Status.choices, default=Status.TRAINING)
    source = models.CharField(max_length=10, choices=Source.choices, default=Source.APPROVED)
    campaign_ids = models.JSONField(
        null=True,
        blank=True,
        help_text="Build campaigns the demonstrations came from; empty = all build campaigns.",
    )
    synthetic = models.JSONField(
        null=True,
        blank=True,
        help_text="For synthetic versions: the generator's arguments (n_per_class, random_state).",
    )
    parameters = models.JSONField(
        null=True, blank=True, editable=False, help_text="GoalModel.to_dict() of the fit."
    )
    candidate_pool = models.BinaryField(
        null=True,
        blank=True,
        editable=False,
        help_text=(
            "CandidatePool.to_bytes() of the training demonstrations (what /candidates/ "
            "searches); empty for versions trained before pools were stored."
        ),
    )
    training_size = models.PositiveIntegerField(default=0)
    metrics = models.JSONField(default=dict, blank=True)
    error = models.TextField(blank=True)
    requested_by = models.ForeignKey(
        settings.AUTH_USER_MODEL,
        null=True,
        blank=True,
        on_delete=models.SET_NULL,
        related_name="+",
    )
    requested_by_client = models.ForeignKey(
        "accounts.RobotClient",
        null=True,
        blank=True,
        on_delete=models.SET_NULL,
        related_name="+",
        help_text="The robot that asked for it (told by webhook when it is done).",
    )
    created_at = models.DateTimeField(auto_now_add=True)
    trained_at = models.DateTimeField(null=True, blank=True)

    objects = GoalModelVersionManager()

    class Meta:
        ordering = ["-version"]
        verbose_name = "goal model version"
        constraints = [
            models.CheckConstraint(
                condition=Q(status__in=["training", "ready", "failed"]),
                name="robots_goalmodel_status_valid",
            ),
            models.CheckConstraint(
                condition=Q(source__in=["approved", "synthetic"]),
                name="robots_goalmodel_source_valid",
            ),
            models.CheckConstraint(
                condition=~Q(status="ready")
                | (Q(parameters__isnull=False) & Q(trained_at__isnull=False)),
                name="robots_goalmodel_ready_has_parameters",
            ),
        ]
        indexes = [models.Index(fields=["status", "-version"], name="robots_goalmodel_serving")]

    def __str__(self) -> str:
        return f"goal model v{self.version} ({self.status})"
