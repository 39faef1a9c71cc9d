"""API routes of the label system, mounted under /api/v1/ (see ``crowdplatform.labels.api``)."""

from rest_framework.routers import DefaultRouter

from crowdplatform.labels.api import AttributeGroupViewSet, ImageViewSet, LabelRequestViewSet

router = DefaultRouter()
router.include_root_view = False
router.register("images", ImageViewSet, basename="labels-image")
router.register("label-requests", LabelRequestViewSet, basename="labels-label-request")
router.register("attribute-groups", AttributeGroupViewSet, basename="labels-attribute-group")

urlpatterns = router.urls
