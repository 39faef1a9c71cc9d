"""The robot's user's pages under /imitate/ (namespace "learning"; see robots.learning.views)."""

from django.urls import path

from robots.learning import views

app_name = "learning"

urlpatterns = [
    path("imitate/", views.imitate, name="imitate"),
    path("imitate/<int:pk>/", views.imitate_detail, name="imitate-detail"),
    path("imitate/<int:pk>/state/", views.imitate_state, name="imitate-state"),
    path("imitate/<int:pk>/advance/", views.imitate_advance, name="imitate-advance"),
    path("imitate/<int:pk>/choose/", views.imitate_choose, name="imitate-choose"),
    path("imitate/<int:pk>/render.png", views.imitate_render, name="imitate-render"),
]
