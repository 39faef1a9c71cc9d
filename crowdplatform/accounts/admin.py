"""Robot clients and tokens in the requester's workplace."""

from __future__ import annotations

from axes.models import AccessAttempt
from django.contrib import admin, messages

from crowdplatform.accounts.models import RobotClient, RobotToken, WorkerProfile, WorkerSkill
from crowdplatform.accounts.services import (
    robot_token_issue,
    robot_token_revoke,
    robot_webhook_secret_rotate,
)
from crowdplatform.core.tenancy import TenantAdminMixin, TenantInlineMixin


class RobotTokenInline(TenantInlineMixin, admin.TabularInline):
    model = RobotToken
    extra = 0
    fields = ("prefix", "label", "created_at", "last_used_at", "revoked_at")
    readonly_fields = ("prefix", "created_at", "last_used_at")
    can_delete = False
    show_change_link = False

    def has_add_permission(self, request, obj=None) -> bool:
        return False  # tokens are issued with the action, which shows them once


@admin.register(RobotClient)
class RobotClientAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = ("name", "owner", "verified", "is_active", "active_tokens", "created_at")
    list_filter = ("verified", "is_active")
    search_fields = ("name", "owner__username")
    readonly_fields = ("created_at",)
    fields = ("name", "owner", "verified", "is_active", "webhook_url", "created_at")
    inlines = [RobotTokenInline]
    actions = ["issue_token", "revoke_tokens", "rotate_webhook_secret", "mark_verified"]

    @admin.display(description="active tokens")
    def active_tokens(self, obj: RobotClient) -> int:
        return obj.tokens.filter(revoked_at__isnull=True).count()

    @admin.action(description="Issue a new token (shown once)", permissions=["change"])
    def issue_token(self, request, queryset) -> None:
        for client in queryset:
            raw = robot_token_issue(client=client, label=f"admin:{request.user.get_username()}")
            self.message_user(
                request,
                f"New token for {client.name} (copy it now, it is not shown again): {raw}",
                messages.WARNING,
            )

    @admin.action(description="Revoke all tokens", permissions=["change"])
    def revoke_tokens(self, request, queryset) -> None:
        tokens = RobotToken.objects.filter(client__in=queryset, revoked_at__isnull=True)
        n = 0
        for token in tokens:
            robot_token_revoke(token=token)
            n += 1
        self.message_user(request, f"Revoked {n} token(s).")

    @admin.action(description="Rotate the webhook secret (shown once)", permissions=["change"])
    def rotate_webhook_secret(self, request, queryset) -> None:
        for client in queryset:
            secret = robot_webhook_secret_rotate(client=client)
            self.message_user(
                request,
                f"New webhook secret for {client.name} (copy it now, it is not shown again; "
                f"deliveries from now on are signed with it): {secret}",
                messages.WARNING,
            )

    def get_actions(self, request):
        actions = super().get_actions(request)
        if not request.user.is_superuser:
            actions.pop("mark_verified", None)
        return actions

    def get_readonly_fields(self, request, obj=None):
        readonly = list(super().get_readonly_fields(request, obj))
        if not request.user.is_superuser:
            readonly += ["owner", "verified"]  # a requester cannot give robots away or verify them
        return readonly

    def save_model(self, request, obj, form, change):
        if not change and not request.user.is_superuser:
            obj.owner = request.user
        super().save_model(request, obj, form, change)

    @admin.action(description="Mark as verified", permissions=["change"])
    def mark_verified(self, request, queryset) -> None:
        if not request.user.is_superuser:
            self.message_user(request, "Only platform admins verify robots.", messages.ERROR)
            return
        n = queryset.update(verified=True)
        self.message_user(request, f"{n} client(s) verified.")


@admin.register(RobotToken)
class RobotTokenAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = ("client", "prefix", "label", "created_at", "last_used_at", "revoked_at")
    list_filter = ("client",)
    readonly_fields = ("client", "prefix", "created_at", "last_used_at")
    fields = ("client", "prefix", "label", "created_at", "last_used_at", "revoked_at")
    actions = ["revoke"]

    def has_add_permission(self, request) -> bool:
        return False

    @admin.action(description="Revoke selected tokens", permissions=["change"])
    def revoke(self, request, queryset) -> None:
        n = 0
        for token in queryset.filter(revoked_at__isnull=True):
            robot_token_revoke(token=token)
            n += 1
        self.message_user(request, f"Revoked {n} token(s).")


@admin.register(WorkerProfile)
class WorkerProfileAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = ("user", "display_name", "created_at")
    search_fields = ("user__username", "display_name")


@admin.register(AccessAttempt)
class LoginLockoutAdmin(TenantAdminMixin, admin.ModelAdmin):
    """Failed log-ins counted by django-axes (platform admins): who is locked, and unlock."""

    list_display = ("username", "ip_address", "failures_since_start", "attempt_time")
    search_fields = ("username", "ip_address")
    readonly_fields = (
        "username",
        "ip_address",
        "user_agent",
        "failures_since_start",
        "attempt_time",
    )
    fields = readonly_fields
    actions = ["unlock"]

    def has_add_permission(self, request) -> bool:
        return False

    @admin.action(description="Unlock (forget these failed log-ins)", permissions=["delete"])
    def unlock(self, request, queryset) -> None:
        n, _ = queryset.delete()
        self.message_user(request, f"{n} lock-out record(s) removed.", messages.SUCCESS)


@admin.register(WorkerSkill)
class WorkerSkillAdmin(admin.ModelAdmin):
    """Every worker's one skill record (refreshed by beat tasks; read-only here)."""

    list_display = (
        "user",
        "reliability",
        "honeypots_seen",
        "honeypots_correct",
        "gold_seen",
        "gold_correct",
        "game_answers",
        "game_accuracy",
        "refreshed_at",
    )
    search_fields = ("user__username",)
    ordering = ("reliability",)
    readonly_fields = (*list_display, "confusion")

    def has_add_permission(self, request) -> bool:
        return False

    def has_change_permission(self, request, obj=None) -> bool:
        return False
