from django.apps import AppConfig


class TilegameConfig(AppConfig):
    """The game: sessions, Proof of Play, atlas, leaderboard, /play/."""

    name = "tilegame"
    verbose_name = "Tile-matching game"
    nav_links = [
        ("Play", "play", "Match tiles; every match of an unknown tile labels a robot's image."),
        ("Leaderboard", "leaderboard", "The players with the most experience."),
    ]

    def ready(self) -> None:
        from crowdplatform.labels import activity
        from tilegame.activity import GameActivity

        activity.register("game", GameActivity())

    def profile_section(self, user):
        from tilegame.views import profile_section

        return profile_section(user)
