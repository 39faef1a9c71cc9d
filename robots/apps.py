from django.apps import AppConfig


class RobotsConfig(AppConfig):
    """Robot-client REST API, the Python client SDK, learned models, simulated robots."""

    name = "robots"
    verbose_name = "Robots and learning"
