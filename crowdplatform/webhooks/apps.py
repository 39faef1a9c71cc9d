from django.apps import AppConfig


class WebhooksConfig(AppConfig):
    """Webhook deliveries (an outbox), Standard Webhooks signing, the deliver task."""

    name = "crowdplatform.webhooks"
    label = "webhooks"
    verbose_name = "Webhooks"
