"""API routes of the label system, mounted under /api/v1/ (see ``tilegame.api``)."""

from rest_framework.routers import DefaultRouter

from .api import AttributeGroupViewSet, ImageViewSet, LabelRequestViewSet

router = DefaultRouter()
router.include_root_view = False
router.register("images", ImageViewSet, basename="tilegame-image")
router.register("label-requests", LabelRequestViewSet, basename="tilegame-label-request")
router.register("attribute-groups", AttributeGroupViewSet, basename="tilegame-attribute-group")

urlpatterns = router.urls

from django.urls import include, path  # noqa: E402  (the game API lives in tilegame.game)

urlpatterns += [path("game/", include("tilegame.game.api_urls"))]
