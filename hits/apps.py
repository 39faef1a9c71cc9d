from django.apps import AppConfig


class HitsConfig(AppConfig):
    """Campaigns, HITs, assignments, qualifications and gold; worker pages; admin."""

    name = "hits"
    verbose_name = "HITs and campaigns"
