"""Campaigns, HITs, assignments, qualifications, gold, the worker ledger and blocks.

The concepts mirror Mechanical Turk (seed 002 §II) so requesters feel at home:

* a :class:`Campaign` is a HIT type plus a batch (title, reward, assignments per HIT,
  durations, qualification requirements), owned by a requester *or* a robot client;
* a :class:`HIT` is one item with a kind-specific payload;
* an :class:`Assignment` is one worker on one HIT:
  ``accepted -> submitted -> approved | rejected``, or ``accepted -> returned | expired``
  (the slot goes back to the pool). A worker never gets the same HIT twice (database
  constraint); a HIT never gets more *live* assignments (accepted, submitted, approved,
  rejected) than the campaign asks for -- ``assignment_accept`` locks the HIT row.

Choices written down here (SPEC: "where the seeds are vague, choose"):

* Rejected assignments keep their slot, as on Mechanical Turk, unless the campaign sets
  ``republish_rejected`` -- then a rejected slot goes back to the pool (useful after a
  spammer's work was rejected wholesale).
* Gold HITs (``is_gold``) have no assignment cap: every worker may do each gold item once,
  so every worker can be scored. They are left out of the progress counts. They are mixed
  into each worker's sequence (:func:`hits.selectors.hit_next_for`): at least one among
  the first five HITs of a campaign, then about ``gold_share``, in random positions.
* Dynamic overlap: a campaign with ``max_assignments_per_hit`` gives a HIT whose answers
  are not confident one more slot at a time (``HIT.extra_assignments``) up to that cap.
* The approval rate of a worker with no reviewed work is 100 % (Mechanical Turk does the
  same), so newcomers can start.
"""

from __future__ import annotations

from decimal import Decimal

from django.conf import settings
from django.core.validators import MaxValueValidator, MinValueValidator
from django.db import models
from django.db.models import F, Q

from crowdplatform.accounts.models import RobotClient

#: The campaign's quality-control settings (gold, spam rule, dynamic overlap), in the order
#: the admin shows them; each is a model field a requester may change at any time.
QUALITY_FIELDS = (
    "spam_min_gold",
    "spam_max_upper",
    "gold_share",
    "gold_feedback",
    "max_assignments_per_hit",
    "overlap_confidence",
    "overlap_max_width",
)


def _one_owner(prefix: str) -> Q:
    return Q(**{f"{prefix}_user__isnull": False, f"{prefix}_client__isnull": True}) | Q(
        **{f"{prefix}_user__isnull": True, f"{prefix}_client__isnull": False}
    )


class Campaign(models.Model):
    """A HIT type plus a batch of HITs."""

    class Status(models.TextChoices):
        DRAFT = "draft", "draft"
        PUBLISHED = "published", "published"
        PAUSED = "paused", "paused"
        FINISHED = "finished", "finished"

    kind = models.CharField(max_length=40, help_text="A registered HIT kind (hits.kinds).")
    title = models.CharField(max_length=200)
    description = models.TextField(blank=True)
    instructions = models.TextField(blank=True)
    reward = models.DecimalField(
        max_digits=8,
        decimal_places=2,
        default=Decimal("0.05"),
        validators=[MinValueValidator(Decimal("0.00"))],
    )
    assignments_per_hit = models.PositiveIntegerField(
        default=3, validators=[MinValueValidator(1), MaxValueValidator(1000)]
    )
    assignment_duration = models.DurationField(help_text="Time a worker has for one HIT.")
    lifetime = models.DurationField(help_text="How long the campaign stays open once published.")
    auto_approval_delay = models.DurationField(
        help_text="Submitted work not reviewed within this delay is approved automatically."
    )
    status = models.CharField(max_length=10, choices=Status.choices, default=Status.DRAFT)
    owner_user = models.ForeignKey(
        settings.AUTH_USER_MODEL,
        null=True,
        blank=True,
        on_delete=models.PROTECT,
        related_name="campaigns",
    )
    owner_client = models.ForeignKey(
        RobotClient, null=True, blank=True, on_delete=models.PROTECT, related_name="campaigns"
    )
    config = models.JSONField(default=dict, blank=True, help_text="Kind-specific inputs.")
    republish_rejected = models.BooleanField(
        default=False, help_text="A rejected assignment gives its slot back to the pool."
    )
    spam_min_gold = models.PositiveIntegerField(
        default=3,
        validators=[MinValueValidator(1)],
        help_text="Gold answers a worker needs before a spam verdict.",
    )
    spam_max_upper = models.DecimalField(
        max_digits=4,
        decimal_places=3,
        default=Decimal("0.4"),
        validators=[MinValueValidator(Decimal("0.001")), MaxValueValidator(Decimal("1"))],
        help_text=(
            "A worker is declared a spammer when even the most favourable gold accuracy "
            "their record allows (the upper end of its 95 % Wilson interval) is below this."
        ),
    )
    gold_share = models.DecimalField(
        max_digits=4,
        decimal_places=3,
        default=Decimal("0.1"),
        validators=[MinValueValidator(Decimal("0")), MaxValueValidator(Decimal("1"))],
        help_text=(
            "Share of a worker's HITs that are gold, in random positions; every worker "
            "meets at least one gold HIT among their first five."
        ),
    )
    gold_feedback = models.BooleanField(
        default=False,
        help_text=(
            "Training phase: right after a gold HIT the worker is told whether they were "
            "right and shown the expected answer."
        ),
    )
    max_assignments_per_hit = models.PositiveIntegerField(
        null=True,
        blank=True,
        validators=[MinValueValidator(1), MaxValueValidator(1000)],
        help_text=(
            "Dynamic overlap: a HIT whose answers do not agree well enough gets one more "
            "assignment at a time, up to this many. Empty: exactly assignments per HIT."
        ),
    )
    overlap_confidence = models.DecimalField(
        max_digits=4,
        decimal_places=3,
        default=Decimal("0.95"),
        validators=[MinValueValidator(Decimal("0.001")), MaxValueValidator(Decimal("1"))],
        help_text="Dynamic overlap, categorical answers: the posterior of the winner to reach.",
    )
    overlap_max_width = models.DecimalField(
        max_digits=5,
        decimal_places=2,
        default=Decimal("1.0"),
        validators=[MinValueValidator(Decimal("0.01"))],
        help_text=(
            "Dynamic overlap, ratings: the widest acceptable 95 % interval of a mean rating."
        ),
    )
    callback_url = models.URLField(
        max_length=500,
        blank=True,
        help_text=(
            "A robot client's campaign: where the platform POSTs its events "
            "(assignment.submitted, campaign.finished); empty for none."
        ),
    )
    on_finish_job = models.JSONField(
        null=True,
        blank=True,
        help_text=(
            "A robot client's campaign: a robot job for it once the campaign finishes, "
            '{"kind", "payload"} (crowdplatform.core.jobspec); empty for none.'
        ),
    )
    created_at = models.DateTimeField(auto_now_add=True)
    published_at = models.DateTimeField(null=True, blank=True)
    expires_at = models.DateTimeField(null=True, blank=True)

    class Meta:
        ordering = ["-created_at", "-id"]
        constraints = [
            models.CheckConstraint(condition=_one_owner("owner"), name="hits_campaign_one_owner"),
            models.CheckConstraint(
                condition=Q(status__in=["draft", "published", "paused", "finished"]),
                name="hits_campaign_status_valid",
            ),
            models.CheckConstraint(
                condition=Q(assignments_per_hit__gte=1), name="hits_campaign_assignments_min"
            ),
            models.CheckConstraint(condition=Q(reward__gte=0), name="hits_campaign_reward_min"),
            models.CheckConstraint(
                condition=Q(max_assignments_per_hit__isnull=True)
                | Q(max_assignments_per_hit__gte=F("assignments_per_hit")),
                name="hits_campaign_max_assignments_min",
                violation_error_message=(
                    "The maximum of assignments per HIT must be at least the assignments per HIT."
                ),
            ),
        ]
        indexes = [models.Index(fields=["status", "expires_at"], name="hits_campaign_open")]

    def __str__(self) -> str:
        return f"{self.title} ({self.kind})"

    @property
    def owner(self):
        """The requester user or robot client that owns the campaign."""
        return self.owner_client if self.owner_client_id else self.owner_user


class HIT(models.Model):
    """One item of a campaign."""

    campaign = models.ForeignKey(Campaign, on_delete=models.CASCADE, related_name="hits")
    payload = models.JSONField(default=dict)
    is_gold = models.BooleanField(default=False)
    gold_answer = models.JSONField(null=True, blank=True)
    extra_assignments = models.PositiveIntegerField(
        default=0,
        help_text="Slots added by dynamic overlap on top of the campaign's assignments per HIT.",
    )
    mturk_hit_id = models.CharField(max_length=64, blank=True, db_index=True)
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["id"]
        verbose_name = "HIT"
        verbose_name_plural = "HITs"
        constraints = [
            models.CheckConstraint(
                condition=Q(is_gold=False) | Q(gold_answer__isnull=False),
                name="hits_hit_gold_has_answer",
            )
        ]

    def __str__(self) -> str:
        return f"HIT {self.pk} of {self.campaign_id}"


class Assignment(models.Model):
    """One worker on one HIT."""

    class Status(models.TextChoices):
        ACCEPTED = "accepted", "accepted"
        SUBMITTED = "submitted", "submitted"
        APPROVED = "approved", "approved"
        REJECTED = "rejected", "rejected"
        RETURNED = "returned", "returned"
        EXPIRED = "expired", "expired"

    hit = models.ForeignKey(HIT, on_delete=models.CASCADE, related_name="assignments")
    worker = models.ForeignKey(
        settings.AUTH_USER_MODEL, on_delete=models.CASCADE, related_name="assignments"
    )
    status = models.CharField(max_length=10, choices=Status.choices, default=Status.ACCEPTED)
    answer = models.JSONField(null=True, blank=True)
    accepted_at = models.DateTimeField()
    deadline = models.DateTimeField()
    submitted_at = models.DateTimeField(null=True, blank=True)
    auto_approve_at = models.DateTimeField(null=True, blank=True)
    reviewed_at = models.DateTimeField(null=True, blank=True)
    feedback = models.TextField(blank=True)
    mturk_assignment_id = models.CharField(max_length=64, blank=True, db_index=True)

    class Meta:
        ordering = ["-accepted_at", "-id"]
        constraints = [
            models.UniqueConstraint(
                fields=["hit", "worker"], name="hits_one_assignment_per_worker"
            ),
            models.CheckConstraint(
                condition=Q(
                    status__in=[
                        "accepted",
                        "submitted",
                        "approved",
                        "rejected",
                        "returned",
                        "expired",
                    ]
                ),
                name="hits_assignment_status_valid",
            ),
            models.CheckConstraint(
                condition=Q(status__in=["accepted", "returned", "expired"])
                | Q(submitted_at__isnull=False, answer__isnull=False),
                name="hits_assignment_submitted_has_answer",
            ),
        ]
        indexes = [
            models.Index(fields=["status", "deadline"], name="hits_assignment_due"),
            models.Index(fields=["status", "auto_approve_at"], name="hits_assignment_autoapprove"),
            models.Index(fields=["worker", "status"], name="hits_assignment_worker"),
        ]

    def __str__(self) -> str:
        return f"assignment {self.pk} ({self.status})"


# Statuses that hold a slot of the HIT (returned/expired ones gave it back).
LIVE_STATUSES = ("accepted", "submitted", "approved", "rejected")
REVIEWED_STATUSES = ("approved", "rejected")


class QualificationType(models.Model):
    """A requester-defined qualification test: multiple-choice questions and a pass mark."""

    name = models.CharField(max_length=120, unique=True)
    description = models.TextField(blank=True)
    owner_user = models.ForeignKey(
        settings.AUTH_USER_MODEL,
        null=True,
        blank=True,
        on_delete=models.PROTECT,
        related_name="qualification_types",
    )
    owner_client = models.ForeignKey(
        RobotClient,
        null=True,
        blank=True,
        on_delete=models.PROTECT,
        related_name="qualification_types",
    )
    pass_mark = models.PositiveIntegerField(
        default=80,
        validators=[MaxValueValidator(100)],
        help_text="Minimum score in percent; below it the qualification is not granted.",
    )
    retake_delay = models.DurationField(
        null=True,
        blank=True,
        help_text="Wait before a worker may take the test again; empty = no retakes.",
    )
    is_active = models.BooleanField(default=True)
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["name"]
        constraints = [
            models.CheckConstraint(condition=_one_owner("owner"), name="hits_qualtype_one_owner"),
            models.CheckConstraint(
                condition=Q(pass_mark__lte=100), name="hits_qualtype_pass_mark_max"
            ),
        ]

    def __str__(self) -> str:
        return self.name


class QualificationQuestion(models.Model):
    qualification_type = models.ForeignKey(
        QualificationType, on_delete=models.CASCADE, related_name="questions"
    )
    text = models.TextField()
    choices = models.JSONField(help_text='The options, e.g. ["red", "blue", "green"].')
    correct_choice = models.PositiveIntegerField(help_text="Index (from 0) of the right option.")
    order = models.PositiveIntegerField(default=0)

    class Meta:
        ordering = ["order", "id"]

    def __str__(self) -> str:
        return self.text[:60]


class QualificationScore(models.Model):
    """A worker's result on a qualification test (the latest attempt)."""

    qualification_type = models.ForeignKey(
        QualificationType, on_delete=models.CASCADE, related_name="scores"
    )
    worker = models.ForeignKey(
        settings.AUTH_USER_MODEL, on_delete=models.CASCADE, related_name="qualification_scores"
    )
    score = models.PositiveIntegerField(validators=[MaxValueValidator(100)])
    passed = models.BooleanField(default=False)
    attempts = models.PositiveIntegerField(default=1)
    taken_at = models.DateTimeField()

    class Meta:
        ordering = ["-taken_at"]
        constraints = [
            models.UniqueConstraint(
                fields=["qualification_type", "worker"], name="hits_one_score_per_worker"
            ),
            models.CheckConstraint(condition=Q(score__lte=100), name="hits_score_max"),
        ]

    def __str__(self) -> str:
        return f"{self.worker} · {self.qualification_type}: {self.score}"


class QualificationRequirement(models.Model):
    """What a worker needs to see and accept a campaign's HITs."""

    class System(models.TextChoices):
        APPROVAL_RATE = "approval_rate", "approval rate (%)"
        APPROVED_COUNT = "approved_count", "number of approved HITs"

    class Comparator(models.TextChoices):
        GTE = ">=", "at least"
        LTE = "<=", "at most"
        EQ = "=", "exactly"
        EXISTS = "exists", "has it"

    campaign = models.ForeignKey(Campaign, on_delete=models.CASCADE, related_name="requirements")
    system = models.CharField(max_length=20, choices=System.choices, blank=True)
    qualification_type = models.ForeignKey(
        QualificationType,
        null=True,
        blank=True,
        on_delete=models.PROTECT,
        related_name="requirements",
    )
    comparator = models.CharField(max_length=6, choices=Comparator.choices, default=">=")
    value = models.DecimalField(max_digits=10, decimal_places=2, null=True, blank=True)

    class Meta:
        constraints = [
            models.CheckConstraint(
                condition=(Q(system="") & Q(qualification_type__isnull=False))
                | (~Q(system="") & Q(qualification_type__isnull=True)),
                name="hits_requirement_one_subject",
            ),
            models.CheckConstraint(
                condition=Q(comparator="exists") | Q(value__isnull=False),
                name="hits_requirement_value_needed",
            ),
            models.CheckConstraint(
                condition=Q(comparator__in=[">=", "<=", "=", "exists"]),
                name="hits_requirement_comparator_valid",
            ),
        ]

    def __str__(self) -> str:
        subject = self.get_system_display() if self.system else str(self.qualification_type)
        if self.comparator == "exists":
            return f"{subject}: required"
        return f"{subject} {self.comparator} {self.value.normalize() if self.value else ''}"


class GoldSource(models.TextChoices):
    GOLD = "gold", "gold HIT"
    SUPERVISOR = "supervisor", "supervisor's decision"
    TRIVIAL = "trivial", "trivial work"


class GoldResult(models.Model):
    """Whether a worker's answer to a gold HIT matched the gold answer."""

    assignment = models.OneToOneField(
        Assignment, on_delete=models.CASCADE, related_name="gold_result"
    )
    worker = models.ForeignKey(
        settings.AUTH_USER_MODEL, on_delete=models.CASCADE, related_name="gold_results"
    )
    campaign = models.ForeignKey(Campaign, on_delete=models.CASCADE, related_name="gold_results")
    correct = models.BooleanField()
    source = models.CharField(
        max_length=12,
        choices=GoldSource.choices,
        default=GoldSource.GOLD,
        help_text=(
            "gold: a gold HIT; supervisor: a supervisor's final decision on the HIT; "
            "trivial: blank or trivial work rejected automatically."
        ),
    )
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["-created_at"]

    def __str__(self) -> str:
        return f"{self.worker}: {'right' if self.correct else 'wrong'} on {self.assignment_id}"


class LedgerEntry(models.Model):
    """Money owed to a worker: one reward per approved assignment, bonuses, reversals.

    Entries are never deleted nor changed: when a declared spammer's approved work is
    rejected, each of its entries not yet paid out gets one ``reversal`` entry of the
    opposite amount (``reverses`` points at it), so the sum over a worker's entries is
    what the platform owes them and the history stays readable.
    """

    class Kind(models.TextChoices):
        REWARD = "reward", "reward"
        BONUS = "bonus", "bonus"
        REVERSAL = "reversal", "reversal"

    worker = models.ForeignKey(
        settings.AUTH_USER_MODEL, on_delete=models.PROTECT, related_name="ledger_entries"
    )
    amount = models.DecimalField(max_digits=10, decimal_places=2)
    kind = models.CharField(max_length=10, choices=Kind.choices)
    assignment = models.ForeignKey(
        Assignment, on_delete=models.PROTECT, related_name="ledger_entries"
    )
    campaign = models.ForeignKey(Campaign, on_delete=models.PROTECT, related_name="ledger_entries")
    reason = models.CharField(max_length=500, blank=True)
    reverses = models.OneToOneField(
        "self",
        null=True,
        blank=True,
        on_delete=models.PROTECT,
        related_name="reversal",
        help_text="The reward or bonus this reversal takes back.",
    )
    paid_at = models.DateTimeField(
        null=True,
        blank=True,
        help_text="When the amount was paid out (empty: still owed, so it can be reversed).",
    )
    created = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["-created", "-id"]
        verbose_name_plural = "ledger entries"
        constraints = [
            models.UniqueConstraint(
                fields=["assignment"],
                condition=Q(kind="reward"),
                name="hits_one_reward_per_assignment",
            ),
            models.CheckConstraint(
                condition=Q(kind__in=["reward", "bonus"], amount__gte=0, reverses__isnull=True)
                | Q(kind="reversal", amount__lt=0, reverses__isnull=False),
                name="hits_ledger_sign_by_kind",
            ),
            models.CheckConstraint(
                condition=Q(kind__in=["reward", "bonus", "reversal"]),
                name="hits_ledger_kind_valid",
            ),
        ]

    def __str__(self) -> str:
        return f"{self.kind} {self.amount} to {self.worker}"


class WorkerBlock(models.Model):
    """A requester (user or robot client) no longer wants work from this worker.

    A block with neither requester is platform-wide (made by a platform admin): the worker
    sees and accepts no HIT of anyone.
    """

    requester_user = models.ForeignKey(
        settings.AUTH_USER_MODEL,
        null=True,
        blank=True,
        on_delete=models.CASCADE,
        related_name="worker_blocks_made",
    )
    requester_client = models.ForeignKey(
        RobotClient,
        null=True,
        blank=True,
        on_delete=models.CASCADE,
        related_name="worker_blocks_made",
    )
    worker = models.ForeignKey(
        settings.AUTH_USER_MODEL, on_delete=models.CASCADE, related_name="blocks"
    )
    reason = models.CharField(max_length=500, blank=True)
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["-created_at"]
        constraints = [
            models.CheckConstraint(
                condition=Q(requester_user__isnull=True) | Q(requester_client__isnull=True),
                name="hits_block_at_most_one_requester",
            ),
            models.UniqueConstraint(
                fields=["requester_user", "worker"],
                condition=Q(requester_user__isnull=False),
                name="hits_block_once_per_user",
            ),
            models.UniqueConstraint(
                fields=["requester_client", "worker"],
                condition=Q(requester_client__isnull=False),
                name="hits_block_once_per_client",
            ),
            models.UniqueConstraint(
                fields=["worker"],
                condition=Q(requester_user__isnull=True, requester_client__isnull=True),
                name="hits_block_once_platform",
            ),
        ]

    def __str__(self) -> str:
        if self.platform_wide:
            return f"{self.worker} blocked on the whole platform"
        requester = self.requester_client or self.requester_user
        return f"{self.worker} blocked by {requester}"

    @property
    def platform_wide(self) -> bool:
        return self.requester_user_id is None and self.requester_client_id is None


class SupervisorGrant(models.Model):
    """A trusted worker may adjudicate disputed items (seed 002 §II-C, the supervisor role).

    Granted by a requester (user or robot client) for that requester's campaigns, or, with
    neither requester, platform-wide by a platform admin (every campaign). A supervisor is
    still a worker: the grant gives the adjudication queue page, nothing in the admin.
    """

    worker = models.ForeignKey(
        settings.AUTH_USER_MODEL, on_delete=models.CASCADE, related_name="supervisor_grants"
    )
    requester_user = models.ForeignKey(
        settings.AUTH_USER_MODEL,
        null=True,
        blank=True,
        on_delete=models.CASCADE,
        related_name="supervisor_grants_made",
    )
    requester_client = models.ForeignKey(
        RobotClient,
        null=True,
        blank=True,
        on_delete=models.CASCADE,
        related_name="supervisor_grants_made",
    )
    note = models.CharField(max_length=500, blank=True)
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["-created_at"]
        constraints = [
            models.CheckConstraint(
                condition=Q(requester_user__isnull=True) | Q(requester_client__isnull=True),
                name="hits_supervisor_at_most_one_requester",
            ),
            models.UniqueConstraint(
                fields=["requester_user", "worker"],
                condition=Q(requester_user__isnull=False),
                name="hits_supervisor_once_per_user",
            ),
            models.UniqueConstraint(
                fields=["requester_client", "worker"],
                condition=Q(requester_client__isnull=False),
                name="hits_supervisor_once_per_client",
            ),
            models.UniqueConstraint(
                fields=["worker"],
                condition=Q(requester_user__isnull=True, requester_client__isnull=True),
                name="hits_supervisor_once_platform",
            ),
        ]

    def __str__(self) -> str:
        if self.platform_wide:
            return f"{self.worker} supervises every campaign"
        return f"{self.worker} supervises for {self.requester_client or self.requester_user}"

    @property
    def platform_wide(self) -> bool:
        return self.requester_user_id is None and self.requester_client_id is None


class Adjudication(models.Model):
    """A supervisor's final decision on one HIT: which answer stands, who decided and why.

    ``decision``: ``answer`` (one worker's answer, ``assignment``), ``consensus`` (the
    kind's aggregate as it stood) or ``reject_all``. ``answer`` holds the answer that now
    stands (empty for ``reject_all``); it overrides the aggregate in the results and is the
    gold the involved workers' answers were scored against.
    """

    class Decision(models.TextChoices):
        ANSWER = "answer", "one worker's answer"
        CONSENSUS = "consensus", "the consensus"
        REJECT_ALL = "reject_all", "reject every answer"

    hit = models.OneToOneField(HIT, on_delete=models.CASCADE, related_name="adjudication")
    campaign = models.ForeignKey(Campaign, on_delete=models.CASCADE, related_name="adjudications")
    supervisor = models.ForeignKey(
        settings.AUTH_USER_MODEL, on_delete=models.PROTECT, related_name="adjudications"
    )
    decision = models.CharField(max_length=12, choices=Decision.choices)
    assignment = models.ForeignKey(
        Assignment,
        null=True,
        blank=True,
        on_delete=models.PROTECT,
        related_name="adjudications_won",
    )
    answer = models.JSONField(null=True, blank=True)
    reason = models.CharField(max_length=500)
    flag = models.CharField(max_length=300, blank=True, help_text="Why the item was in the queue.")
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["-created_at"]
        constraints = [
            models.CheckConstraint(
                condition=Q(decision__in=["answer", "consensus", "reject_all"]),
                name="hits_adjudication_decision_valid",
            ),
            models.CheckConstraint(
                condition=~Q(decision="answer") | Q(assignment__isnull=False),
                name="hits_adjudication_answer_names_assignment",
            ),
        ]

    def __str__(self) -> str:
        return f"HIT {self.hit_id}: {self.get_decision_display()} by {self.supervisor}"


class Pipeline(models.Model):
    """Outline these images, group the consensus masks, return the clusters (seed 002 §III-C).

    ``stage`` moves ``outline -> group -> done``; each stage's campaign is posted when the
    previous one is complete (:mod:`hits.services.pipelines`). ``status`` is ``running``
    until the clusters are in (``done``) or a stage cannot go on (``failed``, ``error``).
    """

    class Stage(models.TextChoices):
        OUTLINE = "outline", "outline"
        GROUP = "group", "group"
        DONE = "done", "done"

    class Status(models.TextChoices):
        RUNNING = "running", "running"
        DONE = "done", "done"
        FAILED = "failed", "failed"

    title = models.CharField(max_length=200)
    owner_user = models.ForeignKey(
        settings.AUTH_USER_MODEL,
        null=True,
        blank=True,
        on_delete=models.PROTECT,
        related_name="pipelines",
    )
    owner_client = models.ForeignKey(
        RobotClient, null=True, blank=True, on_delete=models.PROTECT, related_name="pipelines"
    )
    image_ids = models.JSONField(default=list)
    settings = models.JSONField(
        default=dict,
        blank=True,
        help_text="Per-stage inputs: outline/group configs and campaign fields.",
    )
    stage = models.CharField(max_length=10, choices=Stage.choices, default=Stage.OUTLINE)
    status = models.CharField(max_length=10, choices=Status.choices, default=Status.RUNNING)
    outline_campaign = models.OneToOneField(
        Campaign,
        null=True,
        blank=True,
        on_delete=models.SET_NULL,
        related_name="pipeline_outline",
    )
    group_campaign = models.OneToOneField(
        Campaign,
        null=True,
        blank=True,
        on_delete=models.SET_NULL,
        related_name="pipeline_group",
    )
    crops = models.JSONField(
        default=list, blank=True, help_text="The masked crops posted to the group stage."
    )
    clusters = models.JSONField(null=True, blank=True)
    callback_url = models.URLField(max_length=500, blank=True)
    error = models.CharField(max_length=500, blank=True)
    created_at = models.DateTimeField(auto_now_add=True)
    updated_at = models.DateTimeField(auto_now=True)

    class Meta:
        ordering = ["-created_at", "-id"]
        constraints = [
            models.CheckConstraint(condition=_one_owner("owner"), name="hits_pipeline_one_owner"),
            models.CheckConstraint(
                condition=Q(stage__in=["outline", "group", "done"]),
                name="hits_pipeline_stage_valid",
            ),
            models.CheckConstraint(
                condition=Q(status__in=["running", "done", "failed"]),
                name="hits_pipeline_status_valid",
            ),
        ]
        indexes = [models.Index(fields=["status", "stage"], name="hits_pipeline_running")]

    def __str__(self) -> str:
        return f"{self.title} ({self.stage}, {self.status})"
