"""Routes of the game API, mounted at /api/v1/game/ by ``tilegame.api_urls``."""

from django.urls import path
from rest_framework.routers import DefaultRouter

from .api import GameSessionViewSet, LeaderboardView, PlayerView

router = DefaultRouter()
router.include_root_view = False
router.register("sessions", GameSessionViewSet, basename="game-session")

urlpatterns = [
    path("leaderboard/", LeaderboardView.as_view(), name="game-leaderboard"),
    path("player/", PlayerView.as_view(), name="game-player"),
    *router.urls,
]
