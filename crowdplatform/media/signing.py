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

What is *stored* (a HIT payload's ``image_url``) is :func:`media_reference`: the
``MEDIA_URL`` path with ``?ref=<HMAC of the name>``, no expiry. It fetches nothing (the
serving view wants ``expires`` and ``signature``), but it shows that platform code made it
after checking who may see the file, so pages turn it into a fresh signed URL when they
are rendered (:func:`item_url`, the template filters ``media_src`` and ``media_items``).
A path a robot writes into a payload itself has no valid ``ref`` and is never signed.
"""

from __future__ import annotations

import math
import time
from urllib.parse import parse_qs, unquote, urlencode, urlsplit

from django.conf import settings
from django.core.files.storage import default_storage
from django.core.signing import Signer
from django.utils.crypto import constant_time_compare
from django.utils.encoding import filepath_to_uri

SALT = "crowdplatform.media.url"
REF_SALT = "crowdplatform.media.reference"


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


def ref_of(name: str) -> str:
    return Signer(salt=REF_SALT).signature(name)


def media_reference(name: str) -> str:
    """What payloads store for a stored file: not fetchable, signable when rendered."""
    return f"{media_prefix()}{filepath_to_uri(name)}?{urlencode({'ref': ref_of(name)})}"


def _ref_ok(url: str, name: str) -> bool:
    query = parse_qs(urlsplit(url).query)
    refs = query.get("ref") or [""]
    return constant_time_compare(refs[0], ref_of(name))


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
    return f"{media_prefix()}{filepath_to_uri(name)}?{query}"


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
    """``item[key]``, signed anew when platform code put it there: a
    :func:`media_reference` (its ``ref`` checks out), or the URL of an image the item
    names by ``image_id`` (whose ownership the HIT kinds checked; payloads stored before
    references had a ``ref``).

    A media path a payload gives directly is returned as it is: signing it would let a
    robot show (and so obtain) a file it did not upload by naming its path.
    """
    if not isinstance(item, dict):
        return ""
    url = item.get(key) or ""
    if not isinstance(url, str):
        return ""
    name = name_of(url)
    if name is None:
        return url
    if item.get("image_id") is not None or _ref_ok(url, name):
        return signed_url(name)
    return url


def items_signed(items, key: str) -> list:
    """``items`` (dicts) with ``key`` made fetchable by :func:`item_url`; others as they are."""
    if not isinstance(items, list):
        return items
    return [{**i, key: item_url(i, key)} if isinstance(i, dict) and key in i else i for i in items]
