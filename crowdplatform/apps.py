from django.apps import AppConfig


class CoreConfig(AppConfig):
    """The project package as an app: platform tasks, load_demo, health checks."""

    name = "crowdplatform"
    label = "core"
    verbose_name = "crowdplatform"

    def ready(self) -> None:
        # Make the Celery app current so @shared_task binds to it in web processes too.
        from crowdplatform.celery import app  # noqa: F401
