from django.apps import AppConfig


class TilegameConfig(AppConfig):
    """Attribute groups, images, labels and label requests, game sessions, Proof of Play."""

    name = "tilegame"
    verbose_name = "Tile-matching game and labels"
    nav_links = [("Play", "play"), ("Leaderboard", "leaderboard")]

    def profile_section(self, user):
        from .game.views import profile_section

        return profile_section(user)
