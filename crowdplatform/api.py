"""API plumbing shared by every app: the v1 router, pagination, JSON errors.

Apps register their viewsets on ``router`` from their own ``api.py`` (imported by
``crowdplatform.urls``), and may add plain paths to ``extra_urlpatterns``.
"""

from __future__ import annotations

import logging
from typing import Any

from django.http import JsonResponse
from rest_framework import status
from rest_framework.pagination import PageNumberPagination
from rest_framework.routers import DefaultRouter
from rest_framework.views import exception_handler as drf_exception_handler

logger = logging.getLogger(__name__)

router = DefaultRouter()
router.include_root_view = False


class Pagination(PageNumberPagination):
    """Page-number pagination: ``?page=N&page_size=M`` (at most 200)."""

    page_size = 50
    page_size_query_param = "page_size"
    max_page_size = 200


def exception_handler(exc: Exception, context: dict[str, Any]):
    """DRF's handler, plus a JSON 500 (no traceback) for anything it does not know."""
    response = drf_exception_handler(exc, context)
    if response is None:
        logger.exception("Unhandled error in API view", exc_info=exc)
        return JsonResponse(
            {"detail": "Internal server error."}, status=status.HTTP_500_INTERNAL_SERVER_ERROR
        )
    return response


def api_not_found(request, *args: Any, **kwargs: Any) -> JsonResponse:
    """The catch-all under /api/: an unknown URL is a JSON 404, never an HTML page."""
    return JsonResponse({"detail": "Not found."}, status=status.HTTP_404_NOT_FOUND)
