"""Middleware keeping every response under /api/ JSON, even when a view crashes; refusing
oversized request bodies before anything reads them, and text no database column takes
(NUL, lone surrogates) in query strings and page forms; and answering 503 with
``Retry-After``, not 500, while the database, the cache or the broker is unreachable."""

from __future__ import annotations

import logging

from django.conf import settings
from django.http import HttpRequest, HttpResponse, JsonResponse

from crowdplatform.core.api import unavailable_error
from crowdplatform.core.outages import RETRY_AFTER_SECONDS, unavailable_service
from crowdplatform.core.text import UnsafeText, find_unsafe_form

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


FORM_TYPES = ("application/x-www-form-urlencoded", "multipart/form-data")

UNAVAILABLE_PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>Briefly unavailable</title></head>
<body><h1>Briefly unavailable</h1>
<p>Part of the site cannot be reached right now. Please try again in a few seconds.</p>
</body></html>
"""


def unsafe_input(request: HttpRequest) -> UnsafeText | None:
    """The first query parameter, or field of a page's form post, holding text no column
    takes. API bodies are checked by their parsers (``crowdplatform.core.parsers``)."""
    problem = find_unsafe_form(request.GET.lists())
    if problem is not None or request.path.startswith("/api/"):
        return problem
    if request.method == "POST" and request.content_type in FORM_TYPES:
        files = ((name, f.name or "") for name, fs in request.FILES.lists() for f in fs)
        return find_unsafe_form(request.POST.lists(), files)
    return None


class ApiJsonErrorsMiddleware:
    """JSON 500s under /api/; a 413 for a declared body over :func:`max_body_bytes`; a 400
    naming the field for a NUL or lone surrogate in a query string or a page's form; a 503
    with ``Retry-After`` (JSON under /api/, a short page elsewhere) when a view fails
    because the database, cache or broker cannot be reached.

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
        unsafe = unsafe_input(request)
        if unsafe is not None:
            return self._unsafe(request, unsafe)
        return self.get_response(request)

    def _unsafe(self, request: HttpRequest, unsafe: UnsafeText) -> HttpResponse:
        if request.path.startswith("/api/"):
            return JsonResponse({unsafe.field: [unsafe.problem]}, status=400)
        return HttpResponse(
            f"{unsafe.field}: {unsafe.problem}",
            status=400,
            content_type="text/plain; charset=utf-8",
        )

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
        service = unavailable_service(exception)
        if service is not None:
            logger.warning("%s: the %s is unavailable (%r)", request.path, service, exception)
            if request.path.startswith("/api/"):
                response: HttpResponse = JsonResponse(unavailable_error(service).body(), status=503)
            else:
                response = HttpResponse(UNAVAILABLE_PAGE, status=503)
            response["Retry-After"] = str(RETRY_AFTER_SECONDS)
            return response
        if not request.path.startswith("/api/"):
            return None
        logger.error("Unhandled error on %s", request.path, exc_info=exception)
        return JsonResponse({"detail": "Internal server error."}, status=500)
