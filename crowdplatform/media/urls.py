"""``<MEDIA_URL><name>``: stored media by signed URL (``MEDIA_STORAGE=local`` only; with
``s3`` the URLs are presigned URLs of the storage service and nothing is mounted here)."""

from __future__ import annotations

from urllib.parse import urlsplit

from django.conf import settings
from django.urls import path

from crowdplatform.media.views import media_serve

urlpatterns = []
if settings.MEDIA_STORAGE == "local":
    # an absolute MEDIA_URL (a media host of its own) is served on its path
    prefix = urlsplit(settings.MEDIA_URL).path.strip("/")
    urlpatterns.append(path(f"{prefix}/<path:name>", media_serve, name="media"))
