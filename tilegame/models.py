"""Models of the game: sessions with their verified state, tiles, the move log, player stats.

* **GameSession** -- one game: player, group, seed, status and the last verified Proof
  of Play (tile codes, attribute ids, canonical state JSON, digest, mirrored numbers,
  refusals, the atlas). Written only while the row is locked.
* **SessionTile** -- one per tile of the session's tile set: its kind (known, unknown =
  an open label request, honeypot = ground truth disguised as unknown), the label behind
  it and an opaque single-session token. Only the server knows which label a token is.
* **MoveBatch** -- every accepted submission's new actions (contiguous: each starts where
  the previous ended), for idempotent resubmission and audit.
* **RefusedSubmission** -- every refused submission (code, detail, index), for audit.
* **PlayerStats** -- XP, the highest level reached, games, scores, matches and the
  honeypot reliability of one player.
* **HoneypotResult** -- one match of a honeypot tile: what the player claimed and whether
  it was the ground truth.
* **HeldBackLabel** -- a ground-truth label held back for honeypots (never a known tile);
  **HoneypotPool** -- a group seen from that pool, for the admin's warnings.
"""

from __future__ import annotations

from django.conf import settings
from django.db import models
from django.db.models import F, Q

from crowdplatform.labels.models import Attribute, AttributeGroup, Label


class GameSession(models.Model):
    """One game a player plays, with its last verified Proof of Play.

    ``seed`` feeds the game's generator (``tilegame.engine``: ``0 <= seed < 2**32``).
    The verified state (the engine's tile codes, the attribute behind each code, the last
    verified state as canonical JSON, how many actions are verified and their digest,
    mirrored numbers for queries, the refusal counter, the atlas) is written only while
    the row is locked. ``action_budget`` / ``action_budget_at`` are the move budget, a
    token bucket (:func:`tilegame.selectors.action_budget`). ``last_activity_at`` is
    bumped on every accepted proof; the label
    system counts a player as active while a session of theirs is active and touched.
    """

    class Status(models.TextChoices):
        ACTIVE = "active", "active"
        FINISHED = "finished", "finished"
        ABANDONED = "abandoned", "abandoned"

    class Closed(models.TextChoices):
        OPEN = "", "open"
        GAME_OVER = "game_over", "game over"
        REFUSALS = "refusals", "too many refused submissions"
        REPLACED = "replaced", "replaced by a newer session"

    player = models.ForeignKey(
        settings.AUTH_USER_MODEL, on_delete=models.CASCADE, related_name="game_sessions"
    )
    attribute_group = models.ForeignKey(
        AttributeGroup, on_delete=models.PROTECT, related_name="game_sessions"
    )
    seed = models.PositiveBigIntegerField()
    status = models.CharField(max_length=16, choices=Status.choices, default=Status.ACTIVE)
    created_at = models.DateTimeField(auto_now_add=True)
    last_activity_at = models.DateTimeField(auto_now_add=True)
    start_level = models.PositiveIntegerField(default=1)
    tile_codes = models.JSONField(default=list, help_text="The engine's tile codes (-1 = unknown).")
    attribute_ids = models.JSONField(
        default=list, help_text="Attribute id behind each engine code."
    )
    state_json = models.TextField(
        blank=True, help_text="Canonical JSON of the last verified state."
    )
    actions_verified = models.PositiveIntegerField(default=0)
    digest = models.CharField(max_length=64, blank=True)
    level = models.PositiveIntegerField(default=1)
    phase = models.PositiveSmallIntegerField(default=0, help_text="0 playing, 1 cleared, 2 over")
    score = models.PositiveIntegerField(default=0)
    total = models.PositiveIntegerField(default=0)
    errors = models.PositiveIntegerField(default=0)
    matches = models.PositiveIntegerField(default=0, help_text="Unknown-tile matches played.")
    labels_matched = models.PositiveIntegerField(
        default=0, help_text="Matches recorded on label requests."
    )
    xp = models.PositiveIntegerField(default=0)
    refusals = models.PositiveIntegerField(default=0)
    action_budget = models.FloatField(
        default=0.0,
        help_text="Actions the session may still send, as of action_budget_at (token bucket).",
    )
    action_budget_at = models.DateTimeField(
        null=True, blank=True, help_text="When action_budget was last updated (empty: full)."
    )
    closed_reason = models.CharField(
        max_length=16, choices=Closed.choices, default=Closed.OPEN, blank=True
    )
    atlas_name = models.CharField(max_length=255, blank=True)
    atlas_columns = models.PositiveSmallIntegerField(default=0)
    tile_size = models.PositiveSmallIntegerField(default=0)
    updated_at = models.DateTimeField(auto_now=True)
    finished_at = models.DateTimeField(null=True, blank=True)

    class Meta:
        ordering = ["-created_at", "-id"]
        indexes = [
            models.Index(
                fields=["attribute_group", "status", "last_activity_at"],
                name="tilegame_session_active_idx",
            )
        ]
        constraints = [
            models.CheckConstraint(condition=Q(seed__lt=2**32), name="tilegame_session_seed_32bit"),
            models.CheckConstraint(condition=Q(phase__in=[0, 1, 2]), name="tilegame_session_phase"),
            models.CheckConstraint(
                condition=Q(level__gte=1, start_level__gte=1), name="tilegame_session_level"
            ),
            models.CheckConstraint(
                condition=Q(total__gte=F("score")), name="tilegame_session_total_gte_score"
            ),
        ]

    def __str__(self) -> str:
        return f"session {self.pk} of {self.player}"


class SessionTile(models.Model):
    """One tile of a session's tile set; ``index`` is its position in the engine's list."""

    class Kind(models.TextChoices):
        KNOWN = "known", "known"
        UNKNOWN = "unknown", "unknown (label request)"
        HONEYPOT = "honeypot", "honeypot (ground truth shown as unknown)"

    session = models.ForeignKey(GameSession, on_delete=models.CASCADE, related_name="tiles")
    index = models.PositiveSmallIntegerField()
    kind = models.CharField(max_length=10, choices=Kind.choices)
    label = models.ForeignKey(Label, on_delete=models.PROTECT, related_name="session_tiles")
    attribute = models.ForeignKey(
        Attribute,
        null=True,
        blank=True,
        on_delete=models.PROTECT,
        related_name="+",
        help_text="The known attribute (known and honeypot tiles).",
    )
    token = models.CharField(max_length=32, unique=True, help_text="Opaque, one session only.")

    class Meta:
        ordering = ["session_id", "index"]
        constraints = [
            models.UniqueConstraint(fields=["session", "index"], name="tilegame_tile_index_unique"),
            models.CheckConstraint(
                condition=Q(kind__in=["known", "unknown", "honeypot"]), name="tilegame_tile_kind"
            ),
            models.CheckConstraint(
                condition=(Q(kind="unknown") & Q(attribute__isnull=True))
                | (~Q(kind="unknown") & Q(attribute__isnull=False)),
                name="tilegame_tile_attribute_iff_known",
            ),
        ]

    def __str__(self) -> str:
        return f"tile {self.index} of session {self.session_id} ({self.kind})"


class MoveBatch(models.Model):
    """The new actions of one accepted submission: actions ``start .. end - 1``."""

    session = models.ForeignKey(GameSession, on_delete=models.CASCADE, related_name="move_batches")
    start = models.PositiveIntegerField()
    end = models.PositiveIntegerField()
    actions = models.JSONField()
    digest = models.CharField(max_length=64, help_text="State digest after the batch.")
    points = models.IntegerField(default=0)
    matches = models.PositiveIntegerField(default=0)
    recorded = models.PositiveIntegerField(default=0)
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["session_id", "start"]
        verbose_name_plural = "move batches"
        constraints = [
            models.UniqueConstraint(
                fields=["session", "start"], name="tilegame_batch_start_unique"
            ),
            models.CheckConstraint(condition=Q(end__gt=F("start")), name="tilegame_batch_nonempty"),
        ]

    def __str__(self) -> str:
        return f"session {self.session_id}: actions {self.start}..{self.end - 1}"


class RefusedSubmission(models.Model):
    """A submission that did not replay (nothing of it was recorded)."""

    session = models.ForeignKey(
        GameSession, on_delete=models.CASCADE, related_name="refused_submissions"
    )
    code = models.CharField(max_length=32)
    detail = models.CharField(max_length=255, blank=True)
    index = models.PositiveIntegerField(null=True, blank=True)
    start = models.PositiveIntegerField(null=True, blank=True)
    actions = models.PositiveIntegerField(default=0, help_text="Number of actions sent.")
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["-created_at", "-id"]

    def __str__(self) -> str:
        return f"session {self.session_id} refused: {self.code}"


class PlayerStats(models.Model):
    """A player's game record: XP, level, scores and honeypot reliability."""

    player = models.OneToOneField(
        settings.AUTH_USER_MODEL,
        on_delete=models.CASCADE,
        primary_key=True,
        related_name="game_stats",
    )
    xp = models.PositiveBigIntegerField(default=0)
    level = models.PositiveIntegerField(default=1, help_text="The highest game level reached.")
    games = models.PositiveIntegerField(default=0)
    total_score = models.PositiveBigIntegerField(default=0)
    best_score = models.PositiveIntegerField(default=0)
    matches = models.PositiveIntegerField(default=0, help_text="Matches recorded on requests.")
    images_labelled = models.PositiveIntegerField(
        default=0,
        help_text="Unknown tiles matched (requests and honeypots alike): the one counter "
        "the player sees.",
    )
    honeypot_seen = models.PositiveIntegerField(default=0)
    honeypot_correct = models.PositiveIntegerField(default=0)
    reliability = models.FloatField(
        default=0.5, help_text="(correct + 1) / (honeypot matches + 2)."
    )
    updated_at = models.DateTimeField(auto_now=True)

    class Meta:
        verbose_name_plural = "player stats"
        indexes = [models.Index(fields=["-xp", "-total_score"], name="tilegame_stats_rank_idx")]
        constraints = [
            models.CheckConstraint(condition=Q(level__gte=1), name="tilegame_stats_level_gte_1"),
            models.CheckConstraint(
                condition=Q(honeypot_correct__lte=F("honeypot_seen")),
                name="tilegame_stats_honeypot_correct_lte_seen",
            ),
            models.CheckConstraint(
                condition=Q(reliability__gte=0, reliability__lte=1),
                name="tilegame_stats_reliability_range",
            ),
        ]

    def __str__(self) -> str:
        return f"{self.player}: level {self.level}, {self.xp} XP"


class HoneypotResult(models.Model):
    """One match of a honeypot tile: the player's claim against the ground truth."""

    player = models.ForeignKey(
        settings.AUTH_USER_MODEL, on_delete=models.CASCADE, related_name="honeypot_results"
    )
    session = models.ForeignKey(
        GameSession, on_delete=models.CASCADE, related_name="honeypot_results"
    )
    label = models.ForeignKey(Label, on_delete=models.PROTECT, related_name="honeypot_results")
    attribute = models.ForeignKey(
        Attribute, on_delete=models.PROTECT, related_name="+", help_text="What the player said."
    )
    correct = models.BooleanField()
    action_index = models.PositiveIntegerField()
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["-created_at", "-id"]
        constraints = [
            models.UniqueConstraint(
                fields=["session", "action_index"], name="tilegame_honeypot_once_per_action"
            )
        ]

    def __str__(self) -> str:
        return f"honeypot {self.label_id} by {self.player}: {'right' if self.correct else 'wrong'}"


class HeldBackLabel(models.Model):
    """A ground-truth label held back for honeypots: never drawn as a known tile.

    The pool of a group (:func:`tilegame.services.honeypot_pool_fill`): per attribute with
    ``n >= 2`` ground-truth labels, ``min(n - 1, max(1, ceil(TILEGAME_HONEYPOT_SHARE x n)))``
    of them, chosen among those never shown as known tiles. A label stays in the pool
    once it is there (only ground-truth labels are drawn from it).
    """

    label = models.OneToOneField(
        Label, on_delete=models.CASCADE, primary_key=True, related_name="held_back"
    )
    group = models.ForeignKey(AttributeGroup, on_delete=models.CASCADE, related_name="+")
    attribute = models.ForeignKey(Attribute, on_delete=models.CASCADE, related_name="+")
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["group_id", "attribute_id", "label_id"]
        indexes = [models.Index(fields=["group", "attribute"], name="tilegame_heldback_group_idx")]

    def __str__(self) -> str:
        return f"label {self.label_id} held back for honeypots"


class HoneypotPool(AttributeGroup):
    """An attribute group seen from its honeypot pool (the admin's warnings)."""

    class Meta:
        proxy = True
        verbose_name = "honeypot pool"


__all__ = [
    "HeldBackLabel",
    "HoneypotPool",
    "GameSession",
    "HoneypotResult",
    "MoveBatch",
    "PlayerStats",
    "RefusedSubmission",
    "SessionTile",
]
