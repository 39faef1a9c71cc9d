from django.apps import AppConfig


class CoreConfig(AppConfig):
    """The project package as an app: platform tasks, load_demo, health checks."""

    name = "crowdplatform"
    label = "core"
    verbose_name = "crowdplatform"

    def ready(self) -> None:
        # Make the Celery app current so @shared_task binds to it in web processes too.
        from crowdplatform.celery import app

        # Register every app's tasks now: services enqueue tasks by name (so a tasks module
        # need not be imported first), and in eager mode an unregistered name would go to
        # the broker instead of running.
        app.autodiscover_tasks(force=True)
        from crowdplatform.core import checks  # noqa: F401  (registers the settings check)
