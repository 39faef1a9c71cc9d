from django.apps import AppConfig


class JobsConfig(AppConfig):
    """Robot jobs: a queue per robot client with idempotent claims, leases and outcomes."""

    name = "robots.jobs"
    label = "jobs"
    verbose_name = "Robot jobs"
