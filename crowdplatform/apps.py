from django.apps import AppConfig


class CoreConfig(AppConfig):
    """The project package as an app: platform tasks, load_demo, health checks."""

    name = "crowdplatform"
    label = "core"
    verbose_name = "crowdplatform"
