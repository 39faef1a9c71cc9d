"""API plumbing shared by every app: pagination, unknown-field refusal, the one exception
handler (domain errors from ``crowdplatform.core.errors`` and Django's request errors as
JSON 4xx, an unreachable database, cache or broker a 503 with ``Retry-After``, anything
else a JSON 500 without a traceback)."""

from __future__ import annotations

import heapq
import logging
from typing import Any

from django.conf import settings
from django.core.exceptions import (
    RequestDataTooBig,
    SuspiciousOperation,
    TooManyFieldsSent,
    TooManyFilesSent,
)
from django.core.exceptions import ValidationError as DjangoValidationError
from django.http import Http404, JsonResponse
from django.urls import Resolver404, resolve
from django.views.decorators.csrf import csrf_exempt
from rest_framework import exceptions, serializers, status
from rest_framework.pagination import PageNumberPagination
from rest_framework.response import Response
from rest_framework.views import exception_handler as drf_exception_handler

from crowdplatform.core.errors import ApplicationError, Unavailable, http_status_of
from crowdplatform.core.outages import RETRY_AFTER_SECONDS, unavailable_service
from crowdplatform.core.text import shown_name

logger = logging.getLogger(__name__)


def unavailable_error(service: str) -> Unavailable:
    """The 503 for a request that failed because ``service`` cannot be reached."""
    return Unavailable(
        f"The service is briefly unavailable (its {service} cannot be reached); try again "
        f"in {RETRY_AFTER_SECONDS} seconds.",
        extra={"retry_after": RETRY_AFTER_SECONDS},
    )


def with_retry_after(response):
    """``response`` with ``Retry-After`` set when it is a 503."""
    if response.status_code == status.HTTP_503_SERVICE_UNAVAILABLE:
        response.setdefault("Retry-After", str(RETRY_AFTER_SECONDS))
    return response


class Pagination(PageNumberPagination):
    """Page-number pagination: ``?page=N&page_size=M`` (at most 200 a page).

    Both are whole numbers from 1, as the schema says: a ``page_size`` that is not one
    (``null``, ``abc``, ``0``) is a 400 naming it, not silently the default; a larger one
    than 200 gets 200. A page past the end is a 404 (``last`` is not a page number here).
    """

    page_size = 50
    page_size_query_param = "page_size"
    max_page_size = 200
    last_page_strings = ()

    def get_page_size(self, request):
        raw = request.query_params.get(self.page_size_query_param)
        if raw is None:
            return self.page_size
        if not raw.isascii() or not raw.isdigit() or int(raw) < 1:
            raise exceptions.ValidationError(
                {
                    self.page_size_query_param: [
                        f"A whole number from 1 (at most {self.max_page_size} are returned)."
                    ]
                }
            )
        return min(int(raw), self.max_page_size)

    def get_schema_operation_parameters(self, view):
        parameters = super().get_schema_operation_parameters(view)
        for parameter in parameters:
            if parameter["name"] in (self.page_query_param, self.page_size_query_param):
                parameter["schema"] = {**parameter["schema"], "minimum": 1}
        return parameters


#: Unknown fields named in a 400; the rest are counted.
UNKNOWN_FIELDS_SHOWN = 5


class RejectUnknownFields:
    """Serializer mixin: a field the endpoint does not take is a 400 naming it.

    Without it a typo (``min_match``, ``hint``) is dropped silently and the request runs
    with the default. Put it first among the bases:
    ``class XSerializer(RejectUnknownFields, serializers.Serializer)``.
    """

    # (drf-spectacular shows this docstring as the description of serializers without
    # one of their own: the details are here.) At most UNKNOWN_FIELDS_SHOWN unknown names
    # are listed, in sorted order and each cut to a few dozen characters, and the others
    # counted under non_field_errors: a million unknown keys get a short 400, built in one
    # pass over the keys (no message per key).

    def to_internal_value(self, data):
        errors = _unknown_field_errors(data, self.fields)  # type: ignore[attr-defined]
        errors.update(_not_text_errors(data, self.fields))  # type: ignore[attr-defined]
        try:
            value = super().to_internal_value(data)  # type: ignore[misc]
        except serializers.ValidationError as exc:
            if not errors or not isinstance(exc.detail, dict):
                raise
            merged = {**exc.detail, **errors}
            if "non_field_errors" in exc.detail and "non_field_errors" in errors:
                merged["non_field_errors"] = [
                    *exc.detail["non_field_errors"],
                    *errors["non_field_errors"],
                ]
            raise serializers.ValidationError(merged) from exc
        if errors:
            raise serializers.ValidationError(errors)
        return value


NOT_TEXT = "Not a valid string: give this field as JSON text (in quotes)."


def _not_text_errors(data: Any, fields: Any) -> dict[str, list[str]]:
    """A JSON number or boolean where the schema says text is refused, not turned into text.

    DRF's ``CharField`` takes ``5`` as ``"5"``; the schema says ``string``, and a client
    sending a number has most likely put a value in the wrong field. Form data is all
    text and is not affected.
    """
    if not isinstance(data, dict):
        return {}
    errors: dict[str, list[str]] = {}
    for name, field in fields.items():
        if field.read_only or name not in data:
            continue
        value = data[name]
        if isinstance(field, serializers.ListField) and isinstance(value, list):
            field, value = (
                field.child,
                next((item for item in value if isinstance(item, int | float)), None),
            )
        if isinstance(field, serializers.CharField) and isinstance(value, int | float):
            errors[name] = [NOT_TEXT]
    return errors


def _unknown_field_errors(data: Any, fields: Any) -> dict[str, list[str]]:
    """``{name: [message]}`` for the first few unknown names, plus a count of the rest."""
    if not hasattr(data, "keys"):
        return {}
    known = list(fields)
    unknown = set(data.keys()).difference(known)
    if not unknown:
        return {}
    message = f"Unknown field; this endpoint takes {', '.join(known)}."
    shown = heapq.nsmallest(UNKNOWN_FIELDS_SHOWN, (str(name) for name in unknown))
    errors: dict[str, list[str]] = {shown_name(name): [message] for name in shown}
    rest = len(unknown) - len(shown)
    if rest:
        errors["non_field_errors"] = [
            f"{len(unknown)} unknown fields; {rest} more not listed. {message}"
        ]
    return errors


def _django_error_response(exc: Exception) -> JsonResponse | None:
    """Django's own request errors as the client errors they are (DRF leaves them to us).

    A body over ``DATA_UPLOAD_MAX_MEMORY_SIZE`` is a 413; too many form fields or files
    and other suspicious input a 400; a Django ``ValidationError`` escaping a service a
    400 naming the fields. Nothing was stored: the view had not got the data yet, or the
    service's transaction rolled back.
    """
    if isinstance(exc, RequestDataTooBig):
        limit = settings.DATA_UPLOAD_MAX_MEMORY_SIZE
        return JsonResponse(
            {"detail": f"The request body is too large (at most {limit} bytes)."},
            status=status.HTTP_413_REQUEST_ENTITY_TOO_LARGE,
        )
    if isinstance(exc, TooManyFieldsSent):
        limit = settings.DATA_UPLOAD_MAX_NUMBER_FIELDS
        return JsonResponse(
            {"detail": f"Too many form fields (at most {limit}); send a JSON body instead."},
            status=status.HTTP_400_BAD_REQUEST,
        )
    if isinstance(exc, TooManyFilesSent):
        limit = settings.DATA_UPLOAD_MAX_NUMBER_FILES
        return JsonResponse(
            {"detail": f"Too many files (at most {limit})."}, status=status.HTTP_400_BAD_REQUEST
        )
    if isinstance(exc, SuspiciousOperation):
        logger.warning("Suspicious API request: %s", exc)
        return JsonResponse({"detail": "Bad request."}, status=status.HTTP_400_BAD_REQUEST)
    if isinstance(exc, DjangoValidationError):
        body = (
            exc.message_dict
            if hasattr(exc, "error_dict")
            else {"non_field_errors": list(exc.messages)}
        )
        return JsonResponse(body, status=status.HTTP_400_BAD_REQUEST)
    return None


NOT_AUTHENTICATED = (
    "Authentication credentials were not provided: robot clients send "
    "'Authorization: Token <token>'; people sign in at /accounts/login/."
)


def _explain(exc: Exception, context: dict[str, Any], response) -> None:
    """Make DRF's generic messages say what to do (and name no model)."""
    if isinstance(exc, Http404):
        # get_object_or_404 says "No Label matches the given query.": the model's name
        # is ours, not the client's; someone else's object and none at all look the same.
        response.data = {"detail": "Not found."}
    elif isinstance(exc, exceptions.NotAuthenticated):
        response.data = {"detail": NOT_AUTHENTICATED}
    elif isinstance(exc, exceptions.UnsupportedMediaType):
        view = context.get("view")
        parsers = getattr(view, "parser_classes", None) or []
        accepted = ", ".join(dict.fromkeys(p.media_type for p in parsers))
        if accepted:
            response.data = {"detail": f"{exc.detail} This endpoint accepts {accepted}."}


def exception_handler(exc: Exception, context: dict[str, Any]):
    """Domain errors by :data:`~crowdplatform.core.errors.HTTP_STATUS`; a database, cache
    or broker that cannot be reached a 503 with ``Retry-After``; then DRF's handler, then
    Django's request errors as 4xx, then a JSON 500 (no traceback) for anything else."""
    if isinstance(exc, ApplicationError):
        return with_retry_after(Response(exc.body(), status=http_status_of(exc)))
    service = unavailable_service(exc)
    if service is not None:
        logger.warning("API request failed: the %s is unavailable (%r)", service, exc)
        error = unavailable_error(service)
        return with_retry_after(Response(error.body(), status=http_status_of(error)))
    response = drf_exception_handler(exc, context)
    if response is not None:
        _explain(exc, context, response)
    else:
        response = _django_error_response(exc)
    if response is None:
        logger.exception("Unhandled error in API view", exc_info=exc)
        return JsonResponse(
            {"detail": "Internal server error."}, status=status.HTTP_500_INTERNAL_SERVER_ERROR
        )
    return response


@csrf_exempt  # changes nothing: a POST to an unknown API URL is a JSON 404, not a CSRF page
def api_not_found(request, *args: Any, **kwargs: Any) -> JsonResponse:
    """The catch-all under /api/: an unknown URL is a JSON 404, never an HTML page.

    A path that only lacks its trailing slash says so (every API path ends in one).
    """
    detail = "Not found."
    path = request.path_info
    if not path.endswith("/"):
        try:
            match = resolve(path + "/")
        except Resolver404:
            match = None
        if match is not None and match.func is not api_not_found:
            detail = f"Not found. Did you mean {request.path}/ (API paths end with a slash)?"
    return JsonResponse({"detail": detail}, status=status.HTTP_404_NOT_FOUND)
