from django.apps import AppConfig


class LabelsConfig(AppConfig):
    """Attribute groups, label requests, matches, acceptance, the rate estimate, label API."""

    name = "crowdplatform.labels"
    label = "labels"
    verbose_name = "Labels"

    def ready(self) -> None:
        # the sweep jobs.dispatch_fired recovers a lost enqueue of an on_accept_job
        from crowdplatform.core.jobspec import register_trigger_source
        from crowdplatform.labels.events import accepted_triggers

        register_trigger_source("labels.accepted", accepted_triggers)
