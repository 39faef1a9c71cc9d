"""Middleware keeping every response under /api/ JSON, even when a view crashes."""

from __future__ import annotations

import logging

from django.http import HttpRequest, JsonResponse

logger = logging.getLogger("crowdplatform.api")


class ApiJsonErrorsMiddleware:
    def __init__(self, get_response):
        self.get_response = get_response

    def __call__(self, request: HttpRequest):
        return self.get_response(request)

    def process_exception(self, request: HttpRequest, exception: Exception):
        if not request.path.startswith("/api/"):
            return None
        logger.error("Unhandled error on %s", request.path, exc_info=exception)
        return JsonResponse({"detail": "Internal server error."}, status=500)
