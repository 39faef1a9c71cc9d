"""Media URLs that cannot be guessed: signed, and valid for a while only.

Nothing under ``MEDIA_URL`` is served to someone who merely knows (or guesses) an image's
name -- its SHA-256 is no secret: a robot that has the same picture knows it. A URL for a
stored file is made by :func:`signed_url`, only in code that has already decided the
caller may see the file (a robot's own images, the task page of a HIT, a game session's
atlas, the requester workplace), and it expires after ``MEDIA_URL_EXPIRY_SECONDS``:

* ``MEDIA_STORAGE=local``: ``<MEDIA_URL><name>?expires=<unix time>&signature=<HMAC>``,
  the HMAC (``django.core.signing``, keyed by ``SECRET_KEY`` with a salt of its own) over
  the name and the expiry time; :mod:`crowdplatform.media.views` checks both before it
  opens anything, so a refused URL says nothing about whether the file exists.
* ``MEDIA_STORAGE=s3``: a presigned ``GET`` of the S3-compatible service (SigV4, made
  locally by botocore, no request to the service), the same lifetime.

The expiry is rounded up to a multiple of half the lifetime, so a page asked for twice in
a row gets the same URL (the browser's cache keeps working) and every URL is valid for at
least the lifetime, at most one and a half times it.

What is *stored* (a HIT payload's ``image_url``) is :func:`media_reference`, the unsigned
``MEDIA_URL`` path, never a signed URL that would expire in the payload; pages turn it
into a fresh signed URL when they are rendered (:func:`fresh_url`, the template filter
``signed_media``).
"""

from __future__ import annotations

import math
import time
from urllib.parse import unquote, urlencode, urlsplit

from django.conf import settings
from django.core.files.storage import default_storage
from django.core.signing import Signer
from django.utils.crypto import constant_time_compare
from django.utils.encoding import filepath_to_uri

SALT = "crowdplatform.media.url"


def _signer() -> Signer:
    return Signer(salt=SALT)


def _message(name: str, expires: int) -> str:
    return f"{name}\n{expires}"


def lifetime() -> int:
    return int(settings.MEDIA_URL_EXPIRY_SECONDS)


def expiry_for(now: float | None = None) -> int:
    """The ``expires`` time of a URL made at ``now``: at least one lifetime away."""
    now = time.time() if now is None else now
    step = max(1, lifetime() // 2)
    return int(math.ceil((now + lifetime()) / step) * step)


def media_prefix() -> str:
    """``MEDIA_URL`` as a URL prefix (a path starting with ``/`` or an absolute URL)."""
    url = settings.MEDIA_URL
    if "://" in url or url.startswith("/"):
        return url
    return "/" + url


def media_reference(name: str) -> str:
    """The unsigned URL of a stored file: what payloads store, not fetchable by itself."""
    return media_prefix() + filepath_to_uri(name)


def signature_of(name: str, expires: int) -> str:
    return _signer().signature(_message(name, expires))


def signature_ok(name: str, expires: str | None, signature: str | None, now: float | None = None):
    """``None`` when ``signature`` signs ``name`` until ``expires`` and that time has not
    passed; otherwise why not (``"unsigned"``, ``"tampered"`` or ``"expired"``)."""
    if not expires or not signature:
        return "unsigned"
    if not expires.isdigit() or len(expires) > 12:
        return "tampered"
    if not constant_time_compare(signature, signature_of(name, int(expires))):
        return "tampered"
    now = time.time() if now is None else now
    if int(expires) < now:
        return "expired"
    return None


def signed_url(name: str, *, now: float | None = None) -> str:
    """A URL that fetches the stored file ``name`` until the expiry (see the module notes)."""
    if not name:
        return ""
    if settings.MEDIA_STORAGE == "s3":
        return default_storage.url(name, expire=lifetime())
    expires = expiry_for(now)
    query = urlencode({"expires": expires, "signature": signature_of(name, expires)})
    return f"{media_reference(name)}?{query}"


def name_of(url: str) -> str | None:
    """The storage name a media URL (unsigned or signed, this site's) points to, or None."""
    if not isinstance(url, str) or not url:
        return None
    prefix = media_prefix()
    parts = urlsplit(url)
    base = url.split("?", 1)[0].split("#", 1)[0]
    if "://" not in prefix:
        if parts.scheme or parts.netloc:
            return None
        base = parts.path
    if not base.startswith(prefix):
        return None
    name = unquote(base[len(prefix) :])
    if not name or name.startswith("/") or ".." in name.split("/"):
        return None
    return name


def fresh_url(url: str) -> str:
    """``url`` signed anew when it points into media storage; any other URL unchanged."""
    name = name_of(url)
    return url if name is None else signed_url(name)


def item_url(item, key: str) -> str:
    """``item[key]``, signed anew when ``item`` names its stored image by ``image_id``.

    A URL a payload gives directly is returned as it is: signing it would let a robot
    show (and so obtain) a file it did not upload by naming its path.
    """
    if not isinstance(item, dict):
        return ""
    url = item.get(key) or ""
    if item.get("image_id") is None or not isinstance(url, str):
        return url if isinstance(url, str) else ""
    return fresh_url(url)
