from django.apps import AppConfig


class LabelsConfig(AppConfig):
    """Attribute groups, label requests, matches, acceptance, the rate estimate, label API."""

    name = "crowdplatform.labels"
    label = "labels"
    verbose_name = "Labels"
