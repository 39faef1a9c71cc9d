"""Middleware keeping every response under /api/ JSON, even when a view crashes, and
refusing oversized request bodies before anything reads them."""

from __future__ import annotations

import logging

from django.conf import settings
from django.http import HttpRequest, HttpResponse, JsonResponse

logger = logging.getLogger("crowdplatform.api")

#: Room for multipart framing and the other form fields next to the largest upload.
BODY_OVERHEAD = 1024 * 1024


def max_body_bytes() -> int:
    """``REQUEST_MAX_BODY_BYTES``, else the larger of Django's in-memory body limit and the
    image byte limit, plus framing overhead (13 MiB with the defaults)."""
    configured = settings.REQUEST_MAX_BODY_BYTES
    if configured is not None:
        return int(configured)
    from crowdplatform.media.images import max_bytes

    return max(settings.DATA_UPLOAD_MAX_MEMORY_SIZE or 0, max_bytes()) + BODY_OVERHEAD


class ApiJsonErrorsMiddleware:
    """JSON 500s under /api/; and a 413 for a declared body over :func:`max_body_bytes`.

    Django caps form fields in memory but streams uploaded files to disk whatever their
    size, and the CSRF check of any page reads a POST body: the size is checked here,
    from ``Content-Length``, before any view or ``process_view`` hook reads a byte.
    (Behind a proxy, also limit the body there, e.g. nginx ``client_max_body_size``.)
    """

    def __init__(self, get_response):
        self.get_response = get_response

    def __call__(self, request: HttpRequest):
        too_big = self._too_big(request)
        if too_big is not None:
            return too_big
        return self.get_response(request)

    def _too_big(self, request: HttpRequest) -> HttpResponse | None:
        try:
            length = int(request.META.get("CONTENT_LENGTH") or 0)
        except ValueError:
            length = 0
        limit = max_body_bytes()
        if length <= limit:
            return None
        message = f"The request body is too large ({length} bytes; at most {limit})."
        if request.path.startswith("/api/"):
            return JsonResponse({"detail": message}, status=413)
        return HttpResponse(message, status=413, content_type="text/plain; charset=utf-8")

    def process_exception(self, request: HttpRequest, exception: Exception):
        if not request.path.startswith("/api/"):
            return None
        logger.error("Unhandled error on %s", request.path, exc_info=exception)
        return JsonResponse({"detail": "Internal server error."}, status=500)
