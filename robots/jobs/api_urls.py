"""API routes of robot jobs, mounted under /api/v1/ (see ``robots.jobs.api``)."""

from rest_framework.routers import DefaultRouter

from robots.jobs.api import RobotJobViewSet

router = DefaultRouter()
router.include_root_view = False
router.register("robot-jobs", RobotJobViewSet, basename="jobs-robot-job")

urlpatterns = router.urls
