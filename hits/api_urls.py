"""Campaign API routes, mounted under /api/v1/ (see ``hits.api``)."""

from django.urls import path
from rest_framework.routers import DefaultRouter

from .api import CampaignViewSet
from .api_kinds import CampaignConsensus, GradingCampaignCreate, PipelineDetail, PipelineList

router = DefaultRouter()
router.include_root_view = False
router.register("campaigns", CampaignViewSet, basename="hits-campaign")

urlpatterns = [
    path("campaigns/grading/", GradingCampaignCreate.as_view(), name="hits-grading-create"),
    path(
        "campaigns/<int:pk>/consensus/", CampaignConsensus.as_view(), name="hits-campaign-consensus"
    ),
    path("pipelines/", PipelineList.as_view(), name="hits-pipeline-list"),
    path("pipelines/<int:pk>/", PipelineDetail.as_view(), name="hits-pipeline-detail"),
    *router.urls,
]
