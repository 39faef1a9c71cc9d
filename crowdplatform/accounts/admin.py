"""Robot clients and tokens in the requester's workplace."""

from __future__ import annotations

from django.contrib import admin, messages
from django.utils import timezone

from .models import RobotClient, RobotToken, WorkerProfile
from .services import robot_token_issue


class RobotTokenInline(admin.TabularInline):
    model = RobotToken
    extra = 0
    fields = ("prefix", "label", "created_at", "last_used_at", "revoked_at")
    readonly_fields = ("prefix", "created_at", "last_used_at")
    can_delete = False
    show_change_link = False

    def has_add_permission(self, request, obj=None) -> bool:
        return False  # tokens are issued with the action, which shows them once


@admin.register(RobotClient)
class RobotClientAdmin(admin.ModelAdmin):
    list_display = ("name", "owner", "verified", "is_active", "active_tokens", "created_at")
    list_filter = ("verified", "is_active")
    search_fields = ("name", "owner__username")
    readonly_fields = ("created_at",)
    fields = ("name", "owner", "verified", "is_active", "webhook_secret", "created_at")
    inlines = [RobotTokenInline]
    actions = ["issue_token", "revoke_tokens", "mark_verified"]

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
        n = RobotToken.objects.filter(client__in=queryset, revoked_at__isnull=True).update(
            revoked_at=timezone.now()
        )
        self.message_user(request, f"Revoked {n} token(s).")

    @admin.action(description="Mark as verified", permissions=["change"])
    def mark_verified(self, request, queryset) -> None:
        n = queryset.update(verified=True)
        self.message_user(request, f"{n} client(s) verified.")


@admin.register(RobotToken)
class RobotTokenAdmin(admin.ModelAdmin):
    list_display = ("client", "prefix", "label", "created_at", "last_used_at", "revoked_at")
    list_filter = ("client",)
    readonly_fields = ("client", "prefix", "created_at", "last_used_at")
    fields = ("client", "prefix", "label", "created_at", "last_used_at", "revoked_at")
    actions = ["revoke"]

    def has_add_permission(self, request) -> bool:
        return False

    @admin.action(description="Revoke selected tokens", permissions=["change"])
    def revoke(self, request, queryset) -> None:
        n = queryset.filter(revoked_at__isnull=True).update(revoked_at=timezone.now())
        self.message_user(request, f"Revoked {n} token(s).")


@admin.register(WorkerProfile)
class WorkerProfileAdmin(admin.ModelAdmin):
    list_display = ("user", "display_name", "created_at")
    search_fields = ("user__username", "display_name")
