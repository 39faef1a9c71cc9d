from django.apps import AppConfig


class LearningConfig(AppConfig):
    """Goal-model versions, their training, the imitation API (seed 000) and the robot's
    user's imitation pages (/imitate/)."""

    name = "robots.learning"
    label = "learning"
    verbose_name = "Robots and learning"

    def profile_section(self, user):
        """For people who own a robot: a link to teach it by example (seed 000 §V-A)."""
        from robots.learning import selectors

        robots = list(selectors.robots_of(user).values_list("name", flat=True))
        if not robots:
            return None
        return {
            "title": "Teach your robot",
            "template": "learning/profile_section.html",
            "context": {
                "robots": robots,
                "requests": selectors.imitation_requests_of(user).count(),
            },
        }
