from django.apps import AppConfig


class TilegameConfig(AppConfig):
    """Attribute groups, images, labels and label requests, game sessions, Proof of Play."""

    name = "tilegame"
    verbose_name = "Tile-matching game and labels"
    nav_links = [
        ("Play", "play", "Match tiles; every match of an unknown tile labels a robot's image."),
        ("Leaderboard", "leaderboard", "The players with the most experience."),
    ]

    def profile_section(self, user):
        from .game.views import profile_section

        return profile_section(user)
