"""The application's errors: what went wrong in domain terms, never an HTTP status.

Services raise these; the one DRF exception handler (``crowdplatform.core.api``) turns
them into responses through :data:`HTTP_STATUS` (the only place that knows the codes).
Each error has a ``code`` (stable, machine-readable), a ``detail`` (for people), an
optional ``field`` (a 400 then names it, ``{field: [detail]}``) and ``extra`` fields
that go into the response body as they are.
"""

from __future__ import annotations

from typing import Any


class ApplicationError(Exception):
    """Base of every domain error the API reports to its caller."""

    default_code = "error"

    def __init__(
        self,
        detail: str,
        *,
        code: str | None = None,
        field: str | None = None,
        extra: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(detail)
        self.detail = detail
        self.code = code or self.default_code
        self.field = field
        self.extra = dict(extra or {})

    def body(self) -> dict[str, Any]:
        if self.field:
            return {self.field: [self.detail]}
        return {"detail": self.detail, "code": self.code, **self.extra}


class InvalidInput(ApplicationError):
    """The request names something that cannot be (a field's value is wrong)."""

    default_code = "invalid"


class NotFound(ApplicationError):
    """No such object for this caller (someone else's object looks the same)."""

    default_code = "not_found"


class Forbidden(ApplicationError):
    """The caller may not do this (e.g. an unverified robot adding ground truth)."""

    default_code = "forbidden"


class Conflict(ApplicationError):
    """The object's state forbids the change (a finished campaign, an accepted label)."""

    default_code = "conflict"


class Unprocessable(ApplicationError):
    """Well-formed but refused on its merits (a proof of play that does not replay)."""

    default_code = "unprocessable"


class RateLimited(ApplicationError):
    """Too much, too fast for this caller."""

    default_code = "rate_limited"


class Unavailable(ApplicationError):
    """A service the request needs is down (database, cache, broker); try again later."""

    default_code = "unavailable"


#: The one mapping from domain errors to HTTP status codes. An error class that derives
#: from two of these (``class TooFast(RateLimited, MoveRefused)``) gets the first in its MRO.
HTTP_STATUS: dict[type[ApplicationError], int] = {
    InvalidInput: 400,
    Forbidden: 403,
    NotFound: 404,
    Conflict: 409,
    Unprocessable: 422,
    RateLimited: 429,
    Unavailable: 503,
    ApplicationError: 400,
}


def http_status_of(exc: ApplicationError) -> int:
    for cls in type(exc).__mro__:
        if cls in HTTP_STATUS:
            return HTTP_STATUS[cls]
    return 400
