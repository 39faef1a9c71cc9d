from django.apps import AppConfig


class LearningConfig(AppConfig):
    """Goal-model versions, their training, and the imitation API (seed 000)."""

    name = "robots.learning"
    label = "learning"
    verbose_name = "Robots and learning"
