"""Admin for the game's records: sessions with their verified state, refusals, players'
stats, and each attribute group's honeypot pool (with a warning where it is too small)."""

from __future__ import annotations

from django.contrib import admin, messages
from django.utils.html import format_html_join

from crowdplatform.core.tenancy import TenantAdminMixin, TenantInlineMixin
from tilegame import selectors
from tilegame.models import (
    GameSession,
    HoneypotPool,
    HoneypotResult,
    PlayerStats,
    RefusedSubmission,
)


class ReadOnlyInline(TenantInlineMixin, admin.TabularInline):
    extra = 0
    can_delete = False

    def has_add_permission(self, request, obj=None) -> bool:
        return False

    def has_change_permission(self, request, obj=None) -> bool:
        return False


class RefusedSubmissionInline(ReadOnlyInline):
    model = RefusedSubmission
    fields = ("created_at", "code", "detail", "index", "start", "actions")
    readonly_fields = fields


@admin.register(GameSession)
class GameSessionAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = ("id", "player", "attribute_group", "status", "seed", "created_at")
    list_filter = ("status", "attribute_group")
    search_fields = ("=id", "player__username")
    list_select_related = ("player", "attribute_group")
    readonly_fields = (
        "player",
        "attribute_group",
        "seed",
        "created_at",
        "last_activity_at",
        "level",
        "phase",
        "score",
        "total",
        "errors",
        "matches",
        "labels_matched",
        "xp",
        "actions_verified",
        "refusals",
        "closed_reason",
        "updated_at",
    )
    inlines = [RefusedSubmissionInline]

    def has_add_permission(self, request) -> bool:
        return False  # sessions start in the game


@admin.register(PlayerStats)
class PlayerStatsAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = (
        "player",
        "level",
        "xp",
        "games",
        "matches",
        "honeypot_seen",
        "honeypot_correct",
        "reliability",
        "updated_at",
    )
    search_fields = ("player__username",)
    ordering = ("-xp",)
    list_select_related = ("player",)
    readonly_fields = list_display

    def has_add_permission(self, request) -> bool:
        return False


@admin.register(HoneypotResult)
class HoneypotResultAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = ("player", "session", "label", "attribute", "correct", "created_at")
    list_filter = ("correct",)
    search_fields = ("player__username",)
    list_select_related = ("player", "label", "attribute")
    readonly_fields = ("player", "session", "label", "attribute", "correct")

    def has_add_permission(self, request) -> bool:
        return False


@admin.register(HoneypotPool)
class HoneypotPoolAdmin(TenantAdminMixin, admin.ModelAdmin):
    """Per attribute group: how much ground truth is held back for honeypots (never shown
    as known tiles) and whether sessions get the honeypots they should."""

    list_display = ("name", "pool", "warning")
    search_fields = ("name",)
    readonly_fields = ("name", "pool", "warning")
    fields = readonly_fields

    def _rows(self, obj) -> list[selectors.PoolRow]:
        cache = getattr(self, "_pool_rows", None)
        if cache is None or cache[0] != obj.pk:
            cache = (obj.pk, selectors.honeypot_pool_rows(obj))
            self._pool_rows = cache
        return cache[1]

    @admin.display(description="held back / ground truth, per attribute")
    def pool(self, obj) -> str:
        return format_html_join(
            ", ", "{}: {}/{}", ((r.name, r.held_back, r.ground_truth) for r in self._rows(obj))
        )

    @admin.display(description="warning")
    def warning(self, obj) -> str:
        return selectors.honeypot_pool_warning(obj, self._rows(obj)) or "–"

    def changelist_view(self, request, extra_context=None):
        for group in self.get_queryset(request).order_by("name", "id")[:50]:
            text = selectors.honeypot_pool_warning(group)
            if text:
                messages.warning(request, f"Honeypot pool of {group.name!r} is too small: {text}.")
        return super().changelist_view(request, extra_context)

    def has_add_permission(self, request) -> bool:
        return False

    def has_change_permission(self, request, obj=None) -> bool:
        return False

    def has_delete_permission(self, request, obj=None) -> bool:
        return False
