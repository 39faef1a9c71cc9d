"""The label system: attribute groups, labels and label requests, matches, the rate estimate.

Seed 001 §2.1: "Each label contains an image reference, bounding box, attribute group,
attribute name, and confidence value. The matches submitted by players are stored in a
separate table and linked to their respective label requests."

Choices (documented here because the seed leaves them open)
----------------------------------------------------------
* **Per-attribute counts** live in :class:`LabelAttributeCount` (one row per label and
  attribute, ``UniqueConstraint(label, attribute)``). ``match_record`` locks the label
  row (``select_for_update``) and then bumps the row with ``F("count") + 1``; since every
  writer of a label's counts holds that lock, counts and ``Label.matches`` are exact
  under concurrency (tested with threads on PostgreSQL).
* **A match is recorded once**: ``UniqueConstraint(game_session, dedupe_key)``. The game
  derives ``dedupe_key`` from the Proof of Play (e.g. the index of the action that
  produced the match), so resubmitting a proof, or a longer proof that starts with the
  same actions, adds nothing; several distinct matches of one label in one session
  (the tile can come back after a refill) are still counted, as in the paper.
* **Images are content-addressed**: one :class:`Image` per SHA-256 (the file is stored
  once), and :class:`ImageUpload` records which robot clients uploaded it. A client may
  only reference images it uploaded itself, so an identical upload by another client
  does not reveal that the image exists.
* **Thresholds** (``min_matches``, ``accept_confidence``) are copied from the group onto
  each label when it is created; a request may override them. ``accept_confidence`` is
  a ``Decimal`` so that acceptance at exactly the threshold is exact.
* **Status**: ``request`` (open, served to games), ``accepted`` (a request that reached
  its thresholds; once *confirmed* (``confirmed_at``) it is ground truth for games too),
  ``ground_truth``
  (seeded by the platform or a verified client), ``withdrawn`` (kept, never served).
"""

from __future__ import annotations

from decimal import Decimal

from django.conf import settings
from django.core.validators import MaxValueValidator, MinValueValidator, RegexValidator
from django.db import models
from django.db.models import Q

from crowdplatform.accounts.models import RobotClient
from crowdplatform.media.models import Image

DEFAULT_MIN_MATCHES = 5
DEFAULT_ACCEPT_CONFIDENCE = Decimal("0.95")

#: Group and attribute names start with a letter, so a group is named by its id (digits)
#: or its name without ambiguity.
name_validator = RegexValidator(
    r"^[a-z][a-z0-9_-]*\Z",
    "Use lower-case letters, digits, '-' and '_', starting with a letter.",
)


class AttributeGroup(models.Model):
    """A set of attributes a player tells apart, e.g. ``stiffness`` = soft/medium/hard.

    ``owner`` is null for platform groups (readable by every client) or a verified robot
    client for its own group (seed 001 §6).
    """

    name = models.CharField(max_length=64, validators=[name_validator])
    description = models.TextField(blank=True)
    owner = models.ForeignKey(
        RobotClient,
        null=True,
        blank=True,
        on_delete=models.PROTECT,
        related_name="attribute_groups",
        help_text="Empty for a platform group.",
    )
    min_matches = models.PositiveIntegerField(
        default=DEFAULT_MIN_MATCHES, validators=[MinValueValidator(1)]
    )
    accept_confidence = models.DecimalField(
        max_digits=5,
        decimal_places=4,
        default=DEFAULT_ACCEPT_CONFIDENCE,
        validators=[MinValueValidator(Decimal("0.0001")), MaxValueValidator(Decimal("1"))],
    )

    class Aggregation(models.TextChoices):
        WEIGHTED = "weighted", "skill-weighted posterior, distinct players"
        SHARE = "share", "share of matches (seed 001's plain rule)"

    aggregation = models.CharField(
        max_length=16,
        choices=Aggregation.choices,
        default=Aggregation.WEIGHTED,
        help_text="How matches become a label (crowdplatform.quality.posterior.decide).",
    )
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["name", "id"]
        constraints = [
            models.UniqueConstraint(
                fields=["name"],
                condition=Q(owner__isnull=True),
                name="labels_group_platform_name_unique",
            ),
            models.UniqueConstraint(
                fields=["owner", "name"], name="labels_group_owner_name_unique"
            ),
            models.CheckConstraint(
                condition=Q(min_matches__gte=1), name="labels_group_min_matches_gte_1"
            ),
            models.CheckConstraint(
                condition=Q(accept_confidence__gt=0, accept_confidence__lte=1),
                name="labels_group_accept_confidence_range",
            ),
        ]

    def __str__(self) -> str:
        return self.name if self.owner_id is None else f"{self.name} ({self.owner})"

    @property
    def is_platform(self) -> bool:
        return self.owner_id is None


class Attribute(models.Model):
    """One attribute of a group, with an optional super-category (seed 001 eq. 2-5)."""

    group = models.ForeignKey(AttributeGroup, on_delete=models.CASCADE, related_name="attributes")
    name = models.CharField(max_length=64, validators=[name_validator])
    supercategory = models.CharField(max_length=64, blank=True)

    class Meta:
        ordering = ["group_id", "name"]
        constraints = [
            models.UniqueConstraint(fields=["group", "name"], name="labels_attribute_unique")
        ]

    def __str__(self) -> str:
        return self.name


class Label(models.Model):
    """A bounding box on an image with an attribute of a group: a request or ground truth."""

    class Status(models.TextChoices):
        REQUEST = "request", "request"
        ACCEPTED = "accepted", "accepted"
        GROUND_TRUTH = "ground_truth", "ground truth"
        WITHDRAWN = "withdrawn", "withdrawn"

    #: Statuses whose labels are known (an accepted one is shown by games only once
    #: confirmed: :func:`crowdplatform.labels.selectors.labels_usable_as_known`).
    KNOWN = (Status.GROUND_TRUTH, Status.ACCEPTED)

    image = models.ForeignKey(Image, on_delete=models.PROTECT, related_name="labels")
    group = models.ForeignKey(AttributeGroup, on_delete=models.PROTECT, related_name="labels")
    attribute = models.ForeignKey(
        Attribute,
        null=True,
        blank=True,
        on_delete=models.PROTECT,
        related_name="labels",
        help_text="The most common match (empty while unresolved).",
    )
    status = models.CharField(max_length=16, choices=Status.choices, default=Status.REQUEST)
    bbox_x = models.PositiveIntegerField()
    bbox_y = models.PositiveIntegerField()
    bbox_w = models.PositiveIntegerField()
    bbox_h = models.PositiveIntegerField()
    confidence = models.FloatField(default=0.0)
    matches = models.PositiveIntegerField(default=0)
    min_matches = models.PositiveIntegerField(validators=[MinValueValidator(1)])
    accept_confidence = models.DecimalField(
        max_digits=5,
        decimal_places=4,
        validators=[MinValueValidator(Decimal("0.0001")), MaxValueValidator(Decimal("1"))],
    )
    hints = models.ManyToManyField(
        Attribute,
        blank=True,
        related_name="hinted_labels",
        help_text="Permissible attributes; empty means any attribute of the group.",
    )
    owner = models.ForeignKey(
        RobotClient,
        null=True,
        blank=True,
        on_delete=models.PROTECT,
        related_name="labels",
        help_text="Empty for platform ground truth.",
    )
    callback_url = models.URLField(max_length=500, blank=True)
    decision = models.JSONField(
        default=dict,
        blank=True,
        help_text="How the label stands: the rule, the players counted, their weights and "
        "the posterior (recomputed on every match; kept once accepted).",
    )
    on_accept_job = models.JSONField(
        null=True,
        blank=True,
        help_text=(
            'A robot job for the owner once the label is accepted: {"kind", "payload"} '
            "(crowdplatform.core.jobspec); empty for none."
        ),
    )
    created_at = models.DateTimeField(auto_now_add=True)
    updated_at = models.DateTimeField(auto_now=True)
    accepted_at = models.DateTimeField(null=True, blank=True)
    confirmed_at = models.DateTimeField(
        null=True,
        blank=True,
        help_text="An accepted crowd label is shown as a known tile or honeypot only once "
        "confirmed (by a requester, or a second acceptance round).",
    )
    withdrawn_at = models.DateTimeField(null=True, blank=True)

    class Meta:
        ordering = ["-created_at", "-id"]
        indexes = [
            models.Index(fields=["group", "status", "created_at"], name="labels_label_queue_idx"),
            models.Index(fields=["owner", "status"], name="labels_label_owner_idx"),
        ]
        constraints = [
            models.CheckConstraint(
                condition=Q(bbox_w__gt=0, bbox_h__gt=0), name="labels_label_bbox_positive"
            ),
            models.CheckConstraint(
                condition=Q(confidence__gte=0, confidence__lte=1),
                name="labels_label_confidence_range",
            ),
            models.CheckConstraint(
                condition=Q(min_matches__gte=1), name="labels_label_min_matches_gte_1"
            ),
            models.CheckConstraint(
                condition=Q(accept_confidence__gt=0, accept_confidence__lte=1),
                name="labels_label_accept_confidence_range",
            ),
            models.CheckConstraint(
                condition=~Q(status__in=["accepted", "ground_truth"]) | Q(attribute__isnull=False),
                name="labels_label_known_has_attribute",
            ),
            models.CheckConstraint(
                condition=~Q(status="accepted") | Q(accepted_at__isnull=False),
                name="labels_label_accepted_has_time",
            ),
            models.CheckConstraint(
                condition=Q(status="ground_truth") | Q(owner__isnull=False),
                name="labels_label_request_has_owner",
            ),
        ]

    def __str__(self) -> str:
        return f"label {self.pk} ({self.status})"

    @property
    def bbox(self) -> list[int]:
        return [self.bbox_x, self.bbox_y, self.bbox_w, self.bbox_h]

    @property
    def is_open(self) -> bool:
        return self.status == self.Status.REQUEST


class LabelAttributeCount(models.Model):
    """Matches of one label for one attribute (updated with ``F()`` under the label lock)."""

    label = models.ForeignKey(Label, on_delete=models.CASCADE, related_name="attribute_counts")
    attribute = models.ForeignKey(Attribute, on_delete=models.PROTECT, related_name="+")
    count = models.PositiveIntegerField(default=0)

    class Meta:
        ordering = ["-count", "attribute__name"]
        constraints = [
            models.UniqueConstraint(
                fields=["label", "attribute"], name="labels_label_attribute_count_unique"
            )
        ]

    def __str__(self) -> str:
        return f"label {self.label_id}: {self.attribute} × {self.count}"


class Match(models.Model):
    """A player's claim, from a cleared chain, that a label shows an attribute."""

    label = models.ForeignKey(Label, on_delete=models.CASCADE, related_name="match_set")
    attribute = models.ForeignKey(Attribute, on_delete=models.PROTECT, related_name="matches")
    # PROTECT: deleting a player must not silently change labels' counts.
    player = models.ForeignKey(
        settings.AUTH_USER_MODEL, on_delete=models.PROTECT, related_name="tile_matches"
    )
    session_ref = models.PositiveBigIntegerField(
        help_text="The game session the match came from (its id; the game owns sessions)."
    )
    dedupe_key = models.CharField(
        max_length=64, help_text="Unique within the session, e.g. the action index."
    )
    weight = models.FloatField(
        default=1.0,
        help_text="The player's reliability when the match was made; 0 while the player "
        "was on probation (stored, weighs nothing).",
    )
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["-created_at", "-id"]
        verbose_name_plural = "matches"
        indexes = [models.Index(fields=["created_at"], name="labels_match_created_idx")]
        constraints = [
            models.UniqueConstraint(
                fields=["session_ref", "dedupe_key"], name="labels_match_once_per_session"
            )
        ]

    def __str__(self) -> str:
        return f"match {self.pk}: label {self.label_id} → {self.attribute}"


class RateEstimate(models.Model):
    """A live estimate of the matching constant ``c_m`` (seed 001 eq. 1), newest wins."""

    c_m = models.FloatField()
    se = models.FloatField()
    sd = models.FloatField(null=True, blank=True)
    windows = models.PositiveIntegerField()
    matches = models.PositiveIntegerField()
    exposure = models.FloatField()
    computed_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["-computed_at", "-id"]
        get_latest_by = "computed_at"
        constraints = [
            models.CheckConstraint(condition=Q(c_m__gte=0), name="labels_rate_cm_nonneg")
        ]

    def __str__(self) -> str:
        return f"c_m = {self.c_m:.5f} s⁻¹ ({self.computed_at:%Y-%m-%d %H:%M})"


__all__ = [
    "Attribute",
    "AttributeGroup",
    "Label",
    "LabelAttributeCount",
    "Match",
    "RateEstimate",
]
