"""Robot jobs: one unit of work the platform dispatches to one robot client.

A job is created ``pending`` (by a trigger through :func:`robots.jobs.services.job_create`,
once per ``(client, key)``), taken by the robot with a claim (``claimed``, with a lease),
reported on (``running``, each progress report renews the lease) and finished with an
outcome (``done`` or ``failed``). A lease that runs out sends the job back to ``pending``
(the beat task ``jobs.requeue_expired``), or to ``failed`` once it has been claimed
``ROBOT_JOB_MAX_ATTEMPTS`` times. A requester may cancel a job that is not finished.

::

    pending ──claim──▶ claimed ──progress──▶ running ──outcome──▶ done | failed
       ▲                  │                     │
       └── lease expired ─┴─────────────────────┘        (any unfinished) ──▶ cancelled
"""

from __future__ import annotations

from django.db import models
from django.db.models import Q


class RobotJob(models.Model):
    class Kind(models.TextChoices):
        BUILD_MODEL = "build_model", "build a model"
        SORT_BOTTLE = "sort_bottle", "sort a bottle"
        GRASP_OBJECT = "grasp_object", "grasp an object"
        GENERIC = "generic", "generic"

    class Status(models.TextChoices):
        PENDING = "pending", "pending"
        CLAIMED = "claimed", "claimed"
        RUNNING = "running", "running"
        DONE = "done", "done"
        FAILED = "failed", "failed"
        CANCELLED = "cancelled", "cancelled"

    #: Held under a lease by a claim.
    ACTIVE = (Status.CLAIMED, Status.RUNNING)
    #: Final: nothing changes any more.
    FINISHED = (Status.DONE, Status.FAILED, Status.CANCELLED)

    client = models.ForeignKey(
        "accounts.RobotClient",
        on_delete=models.CASCADE,
        related_name="jobs",
        help_text="The robot that does the job (and the only one that sees it).",
    )
    kind = models.CharField(max_length=20, choices=Kind.choices)
    key = models.CharField(
        max_length=100,
        help_text="Idempotency key, unique per robot: a trigger that fires twice makes one job.",
    )
    source = models.CharField(
        max_length=64,
        blank=True,
        help_text="What created the job, as text (e.g. 'label:12', 'candidate:3', 'admin').",
    )
    payload = models.JSONField(default=dict, blank=True, help_text="What to do (kind-specific).")
    status = models.CharField(max_length=10, choices=Status.choices, default=Status.PENDING)
    claim_id = models.CharField(
        max_length=64,
        blank=True,
        default="",
        help_text="The robot's id of the claim that holds (or finished) the job.",
    )
    claimed_by = models.ForeignKey(
        "accounts.RobotToken",
        null=True,
        blank=True,
        on_delete=models.SET_NULL,
        related_name="+",
        help_text="The token the current claim came with.",
    )
    attempts = models.PositiveIntegerField(default=0, help_text="Claims so far.")
    lease_seconds = models.PositiveIntegerField(
        null=True, blank=True, help_text="Lease of the current claim; progress renews it."
    )
    lease_until = models.DateTimeField(null=True, blank=True)
    progress = models.JSONField(default=dict, blank=True)
    outcome = models.JSONField(null=True, blank=True)
    created_at = models.DateTimeField(auto_now_add=True)
    claimed_at = models.DateTimeField(null=True, blank=True)
    started_at = models.DateTimeField(
        null=True, blank=True, help_text="First progress report of the current claim."
    )
    finished_at = models.DateTimeField(null=True, blank=True)

    class Meta:
        ordering = ["created_at", "id"]
        verbose_name = "robot job"
        constraints = [
            models.UniqueConstraint(fields=["client", "key"], name="jobs_key_once_per_client"),
            models.CheckConstraint(
                condition=Q(
                    status__in=["pending", "claimed", "running", "done", "failed", "cancelled"]
                ),
                name="jobs_status_valid",
            ),
            models.CheckConstraint(
                condition=~Q(status__in=["claimed", "running"])
                | (Q(lease_until__isnull=False) & ~Q(claim_id="")),
                name="jobs_active_has_lease_and_claim",
            ),
            models.CheckConstraint(
                condition=~Q(status__in=["done", "failed", "cancelled"])
                | Q(finished_at__isnull=False),
                name="jobs_finished_has_time",
            ),
        ]
        indexes = [
            models.Index(fields=["client", "status", "created_at"], name="jobs_queue_idx"),
            models.Index(
                fields=["lease_until"],
                condition=Q(status__in=["claimed", "running"]),
                name="jobs_active_lease_idx",
            ),
            models.Index(
                fields=["client", "claim_id"], condition=~Q(claim_id=""), name="jobs_claim_idx"
            ),
        ]

    def __str__(self) -> str:
        return f"{self.kind} job {self.pk} for {self.client_id} ({self.status})"

    @property
    def subject(self) -> str:
        """How webhook deliveries name the job."""
        return f"robot_job:{self.pk}"
