"""The OpenAPI schema's shared error responses, added to every operation in one place.

``REST_FRAMEWORK["DEFAULT_SCHEMA_CLASS"]`` is :class:`AutoSchema`: drf-spectacular's, plus
the status codes every endpoint can answer besides its own (the views declare only their
successes and any error they document specially). Which ones an operation gets follows
from what it is, the way the one exception handler (``crowdplatform.core.api``) answers:

======  =====================================================  ==========================
code    when                                                   added to
======  =====================================================  ==========================
400     a field or parameter refused (``{field: [message]}``)  every operation
401     no or a bad robot token / no session                   operations that need a caller
403     the caller may not (a person on a robot endpoint,      operations that need a caller
        an unverified robot, a missing CSRF token)
404     no such object for this caller; a page past the end    paths with ``{id}``; paged lists
409     the object's state does not allow it                   POST, PUT, PATCH, DELETE
413     the body is larger than the limit                      operations with a body
415     the body's content type is not one the view reads      operations with a body
429     throttled (``Retry-After``)                            throttled operations (all)
503     the database, cache or broker unreachable              every operation
        (``Retry-After``)
======  =====================================================  ==========================

A 500 is never declared: the fuzz test (tests/core/test_schema_fuzz.py) holds that none
happens.

Request bodies say what the serializers enforce:

* an endpoint's body is declared as JSON only, unless the view names its media types
  (the file uploads declare ``multipart/form-data``). The views read HTML forms too, but
  with HTML-form rules the schema cannot state (an empty field is an omitted one, nested
  objects and lists of lists cannot be sent), so a client that follows the schema sends
  JSON;
* a list that may not be empty (``ListField(allow_empty=False)``, ``min_length``) has
  ``minItems``; a JSON field that may not be null is any JSON value but null;
  ``page``/``page_size`` are whole numbers from 1, also where a view declares them.
"""

from __future__ import annotations

from typing import Any

from drf_spectacular.openapi import AutoSchema as SpectacularAutoSchema
from drf_spectacular.plumbing import ResolvedComponent
from rest_framework import serializers
from rest_framework.permissions import AllowAny

JSON = "application/json"

ERROR_DETAIL = {
    "type": "object",
    "description": "An error: ``detail`` for people, ``code`` (when given) for programs.",
    "properties": {
        "detail": {"type": "string"},
        "code": {"type": "string"},
    },
    "required": ["detail"],
    "additionalProperties": True,
}
VALIDATION_ERROR = {
    "type": "object",
    "description": (
        "Refused input: each refused field (or ``non_field_errors``, or ``detail``) with "
        "its messages."
    ),
    "additionalProperties": True,
}
RETRY_AFTER = {
    "Retry-After": {
        "description": "Seconds to wait before trying again.",
        "schema": {"type": "integer", "minimum": 0},
    }
}

DESCRIPTIONS = {
    "400": "The request was refused: the body names each refused field.",
    "401": "Not authenticated: robot clients send 'Authorization: Token <token>'.",
    "403": "Not allowed for this caller (or, for a browser session, no CSRF token).",
    "404": "Not found (someone else's object looks the same as none at all).",
    "409": "The object's current state does not allow this.",
    "413": "The request body is too large.",
    "415": "The body's content type is not one this endpoint reads.",
    "429": "Too many requests: wait for Retry-After seconds.",
    "503": "Briefly unavailable (database, cache or broker): wait for Retry-After seconds.",
}
WRITES = {"POST", "PUT", "PATCH", "DELETE"}
PAGING = ("page", "page_size")
#: Any JSON value but null (what a JSONField without allow_null takes).
JSON_VALUE = {
    "anyOf": [
        {"type": "object", "additionalProperties": True},
        {"type": "array", "items": {}},
        {"type": "string"},
        {"type": "number"},
        {"type": "boolean"},
    ]
}


def _decimal_text(field: serializers.DecimalField) -> dict[str, Any]:
    """A decimal field as text: at least one digit (drf-spectacular's pattern matched "")
    and no sign when it cannot be negative; its range in the description (a pattern
    cannot state it)."""
    whole = field.max_whole_digits
    places = field.decimal_places
    sign = "" if field.min_value is not None and field.min_value >= 0 else "-?"
    digits = r"\d+" if whole is None else rf"\d{{1,{whole}}}"
    fraction = "" if not places else rf"(?:\.\d{{1,{places}}})?"
    out: dict[str, Any] = {"pattern": rf"^{sign}{digits}{fraction}$"}
    bounds = []
    if field.min_value is not None:
        bounds.append(f"at least {field.min_value}")
    if field.max_value is not None:
        bounds.append(f"at most {field.max_value}")
    if places is not None:
        bounds.append(f"{places} decimal places at most")
    if bounds:
        note = "A decimal, " + ", ".join(bounds) + "."
        out["description"] = f"{field.help_text} {note}" if field.help_text else note
    return out


class AutoSchema(SpectacularAutoSchema):
    """drf-spectacular's AutoSchema with the shared error responses (module notes)."""

    def get_operation(self, path, path_regex, path_prefix, method, registry):
        operation = super().get_operation(path, path_regex, path_prefix, method, registry)
        if operation is None:
            return None
        responses = operation.setdefault("responses", {})
        for parameter in operation.get("parameters") or []:  # also a view's own paging
            schema = parameter.get("schema") or {}
            paging = parameter.get("in") == "query" and parameter.get("name") in PAGING
            if paging and schema.get("type") == "integer":
                schema.setdefault("minimum", 1)
        for code in self.error_codes(operation):
            responses.setdefault(code, self._error_response(code))
        for code in ("429", "503"):  # also when a view declares its own body for them
            if code in responses:
                responses[code].setdefault("headers", RETRY_AFTER)
        return operation

    def map_parsers(self) -> list[str]:
        """The media types of an inferred request body: JSON alone when the view reads it."""
        types = super().map_parsers()
        return [JSON] if JSON in types else types

    def _map_serializer_field(self, field, direction, bypass_extensions=False):
        schema = super()._map_serializer_field(field, direction, bypass_extensions)
        if (
            isinstance(field, serializers.JSONField)
            and not field.allow_null
            and direction == "request"
            and not {"type", "anyOf", "oneOf", "$ref"} & set(schema)
        ):
            schema = {**schema, **JSON_VALUE}
        if isinstance(field, serializers.DecimalField) and schema.get("type") == "string":
            schema.update(_decimal_text(field))
        if (
            isinstance(field, serializers.ListField | serializers.ManyRelatedField)
            and not field.allow_empty
            and schema.get("type") == "array"
        ):
            schema["minItems"] = max(1, schema.get("minItems", 0))
        return schema

    def error_codes(self, operation: dict[str, Any]) -> list[str]:
        codes = ["400"]
        if self._needs_caller():
            codes += ["401", "403"]
        parameters = operation.get("parameters") or []
        if "{" in self.path or any(p.get("name") == "page" for p in parameters):
            codes.append("404")
        if self.method in WRITES:
            codes.append("409")
        if "requestBody" in operation:
            codes += ["413", "415"]
        if self.view.get_throttles():
            codes.append("429")
        codes.append("503")
        return codes

    def _needs_caller(self) -> bool:
        return any(not isinstance(p, AllowAny) for p in self.view.get_permissions())

    def _component(self, name: str, schema: dict[str, Any]) -> dict[str, Any]:
        component = ResolvedComponent(
            name=name, type=ResolvedComponent.SCHEMA, object=name, schema=schema
        )
        self.registry.register_on_missing(component)
        return component.ref

    def _error_response(self, code: str) -> dict[str, Any]:
        schema = (
            self._component("ValidationError", VALIDATION_ERROR)
            if code == "400"
            else self._component("ErrorDetail", ERROR_DETAIL)
        )
        response: dict[str, Any] = {
            "description": DESCRIPTIONS[code],
            "content": {"application/json": {"schema": schema}},
        }
        if code in ("429", "503"):
            response["headers"] = RETRY_AFTER
        return response
