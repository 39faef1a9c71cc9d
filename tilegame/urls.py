"""Pages of the tilegame app (mounted at the site root): the game and its leaderboard."""

from django.urls import path

from tilegame import views

urlpatterns = [
    path("play/", views.play, name="play"),
    path("leaderboard/", views.leaderboard, name="leaderboard"),
]
