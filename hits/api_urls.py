"""Campaign API routes, mounted under /api/v1/ (see ``hits.api``)."""

from rest_framework.routers import DefaultRouter

from .api import CampaignViewSet

router = DefaultRouter()
router.include_root_view = False
router.register("campaigns", CampaignViewSet, basename="hits-campaign")

urlpatterns = router.urls
