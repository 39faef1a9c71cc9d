"""Webhook deliveries in the requester's workplace, with a *Retry* action."""

from __future__ import annotations

from django.contrib import admin, messages

from crowdplatform.core.tenancy import TenantAdminMixin
from crowdplatform.webhooks.models import WebhookDelivery
from crowdplatform.webhooks.services import delivery_retry


@admin.register(WebhookDelivery)
class WebhookDeliveryAdmin(TenantAdminMixin, admin.ModelAdmin):
    list_display = (
        "delivery_id",
        "subject",
        "event",
        "status",
        "attempts",
        "last_status_code",
        "short_error",
        "created_at",
        "delivered_at",
    )
    list_filter = ("status", "event")
    search_fields = ("=delivery_id", "subject", "url")
    list_select_related = ("client",)
    readonly_fields = (
        "delivery_id",
        "subject",
        "event",
        "url",
        "body",
        "status",
        "attempts",
        "last_status_code",
        "last_error",
        "created_at",
        "last_attempt_at",
        "delivered_at",
    )
    actions = ["retry"]

    def has_add_permission(self, request) -> bool:
        return False

    @admin.display(description="last error")
    def short_error(self, obj: WebhookDelivery) -> str:
        return (obj.last_error[:60] + "…") if len(obj.last_error) > 60 else obj.last_error

    @admin.action(description="Retry the selected deliveries", permissions=["change"])
    def retry(self, request, queryset) -> None:
        pending = queryset.exclude(status=WebhookDelivery.Status.DELIVERED)
        n = 0
        for delivery in pending:
            delivery_retry(delivery=delivery)
            n += 1
        self.message_user(request, f"{n} deliver(ies) queued again.", messages.SUCCESS)
