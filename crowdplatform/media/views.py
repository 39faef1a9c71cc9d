"""Stored media served by Django when ``MEDIA_STORAGE=local``: only to a signed URL.

The signature and the expiry are checked before the storage is touched (a refused URL
reveals nothing about which files exist): no signature, a changed name, expiry or
signature, or an expired URL is a 403. The file goes out with the content type of its
extension (the three image formats the uploads are re-encoded to; anything else as
``application/octet-stream`` and as an attachment), ``X-Content-Type-Options: nosniff``,
a ``Content-Disposition`` and a private cache lifetime that ends with the URL. Put this
behind a host name of its own (``MEDIA_BASE_URL``, docs/deploy.md): no cookie of the
application is sent there and nothing served from it runs on the application's origin.
"""

from __future__ import annotations

import time
from pathlib import PurePosixPath

from django.core.exceptions import SuspiciousFileOperation
from django.core.files.storage import default_storage
from django.http import FileResponse, Http404, HttpResponse
from django.views.decorators.http import require_safe

from crowdplatform.media.signing import signature_ok

CONTENT_TYPES = {".png": "image/png", ".jpg": "image/jpeg", ".webp": "image/webp"}

REFUSED = {
    "unsigned": "This media URL is not signed: media is served only to signed URLs.",
    "tampered": "This media URL's signature does not match it.",
    "expired": "This media URL has expired; ask for the object again to get a fresh one.",
}


@require_safe
def media_serve(request, name: str):
    """GET a stored file by its signed URL (``?expires=&signature=``)."""
    expires = request.GET.get("expires")
    problem = signature_ok(name, expires, request.GET.get("signature"))
    if problem is not None:
        response = HttpResponse(REFUSED[problem], status=403, content_type="text/plain")
        response["X-Content-Type-Options"] = "nosniff"
        response["Cache-Control"] = "no-store"
        return response
    try:
        handle = default_storage.open(name, "rb")
    except (OSError, SuspiciousFileOperation) as exc:  # missing, a folder, outside the root
        raise Http404("No such file.") from exc
    filename = PurePosixPath(name).name
    content_type = CONTENT_TYPES.get(PurePosixPath(name).suffix.lower())
    response = FileResponse(
        handle,
        content_type=content_type or "application/octet-stream",
        as_attachment=content_type is None,
        filename=filename,
    )
    if content_type is not None:
        response["Content-Disposition"] = f'inline; filename="{filename}"'
    response["X-Content-Type-Options"] = "nosniff"
    response["Cross-Origin-Resource-Policy"] = "cross-origin"
    response["Content-Security-Policy"] = "default-src 'none'; sandbox"
    remaining = max(0, int(expires or 0) - int(time.time()))
    response["Cache-Control"] = f"private, max-age={remaining}"
    return response
