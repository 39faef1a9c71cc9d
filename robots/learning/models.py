"""Learned models of the robots app: versioned goal models (seed 000, issue 6), the
imitation requests of robots' users (seed 000 §V-A, all seven steps) and the learned task
difficulty of each robot (seed 000's future work).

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

    class Specified(models.TextChoices):
        """Which build answers an approved version learns from (seed 000 §IV-B: "we use
        only the system-specified data"): fully specified HITs by default."""

        FULL = "full", "fully specified answers"
        PARTIAL = "partial", "partially specified answers"
        ANY = "any", "fully and partially specified answers"

    version = models.PositiveIntegerField(unique=True)
    status = models.CharField(max_length=10, choices=Status.choices, default=Status.TRAINING)
    source = models.CharField(max_length=10, choices=Source.choices, default=Source.APPROVED)
    specified = models.CharField(
        max_length=10,
        choices=Specified.choices,
        default=Specified.FULL,
        help_text=(
            "Approved versions: the answers of fully specified build campaigns (the default), "
            "of partially specified ones, or of both."
        ),
    )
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
                condition=Q(specified__in=["full", "partial", "any"]),
                name="robots_goalmodel_specified_valid",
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


class ImitationRequest(models.Model):
    """One run of seed 000's scenario (§V-A) for a robot's user, step by step.

    The user (a person who owns the robot client) builds a model and labels it (step 1);
    the robot posts a fully specified build campaign for that class and distractor classes
    (2), approves the answers and posts rate HITs of ten models of one class (3), trains a
    goal model on them (4), infers the goal of the user's model (5) and finds three
    candidates by d, sd and vd (6); the user picks one and the robot builds it (7, a
    :class:`robots.jobs.models.RobotJob`). ``status`` says where the run stands; every
    result is stored here or in the rows it points at, so nothing is lost on a reload.
    """

    class Status(models.TextChoices):
        COLLECTING = "collecting", "collecting demonstrations"
        RATING = "rating", "rating the demonstrations"
        TRAINING = "training", "training the goal model"
        CHOOSING = "choosing", "waiting for the user's choice"
        BUILDING = "building", "building the chosen model"
        DONE = "done", "built"
        FAILED = "failed", "failed"

    class Builder(models.TextChoices):
        PLATFORM = "platform", "the platform's simulated arm"
        ROBOT = "robot", "the robot client (claims the job over the API)"

    #: Still moving (the beat task looks at these).
    OPEN = (Status.COLLECTING, Status.RATING, Status.TRAINING, Status.BUILDING)

    owner = models.ForeignKey(
        settings.AUTH_USER_MODEL,
        on_delete=models.CASCADE,
        related_name="imitation_requests",
        help_text="The person acting for the robot (they own it).",
    )
    client = models.ForeignKey(
        "accounts.RobotClient",
        on_delete=models.CASCADE,
        related_name="imitation_requests",
        help_text="The robot that collects, learns and builds.",
    )
    status = models.CharField(max_length=12, choices=Status.choices, default=Status.COLLECTING)
    grid = models.JSONField(help_text="The user's model: 81 cell codes, row-major.")
    class_name = models.CharField(max_length=60)
    part_names = models.JSONField(help_text='Red, yellow, green, blue part names ("" unused).')
    distractors = models.JSONField(
        default=list,
        help_text="The other classes the campaign asks for (goal inference needs them).",
    )
    demos_per_class = models.PositiveIntegerField(default=10)
    raters_per_hit = models.PositiveIntegerField(default=3)
    practice_builds = models.PositiveIntegerField(
        default=0,
        help_text=(
            "Approved demonstrations the robot builds before choosing (their outcomes train "
            "its learned difficulty)."
        ),
    )
    builder = models.CharField(max_length=10, choices=Builder.choices, default=Builder.PLATFORM)
    build_campaign = models.ForeignKey(
        "hits.Campaign", null=True, blank=True, on_delete=models.SET_NULL, related_name="+"
    )
    rate_campaign = models.ForeignKey(
        "hits.Campaign", null=True, blank=True, on_delete=models.SET_NULL, related_name="+"
    )
    goal_model = models.ForeignKey(
        GoalModelVersion, null=True, blank=True, on_delete=models.SET_NULL, related_name="+"
    )
    difficulty_model = models.ForeignKey(
        "learning.DifficultyModel",
        null=True,
        blank=True,
        on_delete=models.SET_NULL,
        related_name="+",
    )
    inference = models.JSONField(null=True, blank=True, help_text="Step 5: the inferred goal.")
    candidates = models.JSONField(null=True, blank=True, help_text="Step 6: d, sd, vd.")
    chosen = models.CharField(max_length=2, blank=True, help_text="The user's pick: d, sd or vd.")
    job = models.ForeignKey(
        "jobs.RobotJob", null=True, blank=True, on_delete=models.SET_NULL, related_name="+"
    )
    history = models.JSONField(default=dict, blank=True, help_text="status -> when it began.")
    error = models.TextField(blank=True)
    created_at = models.DateTimeField(auto_now_add=True)
    updated_at = models.DateTimeField(auto_now=True)

    class Meta:
        ordering = ["-created_at", "-id"]
        verbose_name = "imitation request"
        constraints = [
            models.CheckConstraint(
                condition=Q(
                    status__in=[
                        "collecting",
                        "rating",
                        "training",
                        "choosing",
                        "building",
                        "done",
                        "failed",
                    ]
                ),
                name="learning_imitation_status_valid",
            ),
            models.CheckConstraint(
                condition=Q(chosen__in=["", "d", "sd", "vd"]),
                name="learning_imitation_chosen_valid",
            ),
        ]
        indexes = [models.Index(fields=["status"], name="learning_imitation_status")]

    def __str__(self) -> str:
        return f"imitate {self.class_name} for {self.client_id} ({self.status})"


class DifficultyModel(models.Model):
    """The learned task difficulty of one robot, fitted on its own build outcomes.

    :class:`robots.sim.difficulty.LearnedDifficulty` (logistic on block count, abutting
    pairs, boundary closeness, shape) fitted on the robot's finished ``build_model`` jobs,
    compared on held-out builds with seed 000's hand-set ``d = w_n d_n + w_b d_b``.
    ``wins`` is true when the learned model predicts failures better by *both* measures
    (lower log-loss and higher AUC); only then does the ``d`` candidate of an imitation
    request use it (and only while ``IMITATION_LEARNED_DIFFICULTY`` is on).
    """

    client = models.ForeignKey(
        "accounts.RobotClient", on_delete=models.CASCADE, related_name="difficulty_models"
    )
    n_builds = models.PositiveIntegerField()
    failure_rate = models.FloatField()
    comparison = models.JSONField(
        default=dict, help_text="Held-out log-loss and AUC of learned, hand-set d and constant."
    )
    parameters = models.JSONField(help_text="LearnedDifficulty.to_dict() fitted on every build.")
    wins = models.BooleanField(
        default=False, help_text="Learned beats hand-set d on held-out builds (log-loss and AUC)."
    )
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["-created_at", "-id"]
        verbose_name = "learned difficulty"

    def __str__(self) -> str:
        return f"learned difficulty of {self.client_id} ({self.n_builds} builds)"
