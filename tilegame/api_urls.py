"""Routes of the game API, under /api/v1/game/."""

from django.urls import include, path
from rest_framework.routers import DefaultRouter

from tilegame.api import GameSessionViewSet, LeaderboardView, PlayerView

router = DefaultRouter()
router.include_root_view = False
router.register("sessions", GameSessionViewSet, basename="game-session")

urlpatterns = [
    path(
        "game/",
        include(
            [
                path("leaderboard/", LeaderboardView.as_view(), name="game-leaderboard"),
                path("player/", PlayerView.as_view(), name="game-player"),
                *router.urls,
            ]
        ),
    )
]
