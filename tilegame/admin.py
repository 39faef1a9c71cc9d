"""Admin for the game's records: sessions with their verified state, refusals, players' stats."""

from __future__ import annotations

from django.contrib import admin

from crowdplatform.core.tenancy import TenantAdminMixin, TenantInlineMixin
from tilegame.models import GameSession, HoneypotResult, PlayerStats, RefusedSubmission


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
