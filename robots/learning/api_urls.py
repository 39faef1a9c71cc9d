"""Imitation API under /api/v1/imitation/ (see robots.api)."""

from django.urls import path

from robots.learning import api

urlpatterns = [
    path("imitation/infer/", api.InferView.as_view(), name="imitation-infer"),
    path("imitation/candidates/", api.CandidatesView.as_view(), name="imitation-candidates"),
    path("imitation/train/", api.TrainView.as_view(), name="imitation-train"),
    path("imitation/models/", api.ModelListView.as_view(), name="imitation-model-list"),
    path(
        "imitation/models/<int:version>/",
        api.ModelDetailView.as_view(),
        name="imitation-model-detail",
    ),
]
