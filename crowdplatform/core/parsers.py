"""The API's request parsers: DRF's, plus the checks every request body gets at the edge.

- JSON nested deeper than :data:`MAX_JSON_DEPTH` arrays and objects is a 400 naming the
  limit. The depth is measured on the raw text before it is decoded (strings blanked out,
  brackets counted with a cumulative sum), so neither the decoder nor any code after it
  recurses on deep input (Python's own ``json`` module raises ``RecursionError`` near
  1,000 levels, which used to be a 500).
- A NUL character or a lone surrogate in any string, or field name, of a JSON body or a
  form is a 400 naming the field's path (``payloads[3].title``): see
  :mod:`crowdplatform.core.text`.

``REST_FRAMEWORK["DEFAULT_PARSER_CLASSES"]`` names these; a view that sets its own
``parser_classes`` takes them from here too (a test walks every API view).
"""

from __future__ import annotations

import json
import re
from typing import Any

import numpy as np
from rest_framework import parsers
from rest_framework.exceptions import ParseError
from rest_framework.utils.json import strict_constant

from crowdplatform.core.errors import InvalidInput
from crowdplatform.core.text import (
    UnsafeText,
    find_unsafe_form,
    find_unsafe_text,
    may_hold_unsafe_json,
)

#: Deepest nesting of arrays and objects a JSON body may have (the API's own bodies need
#: fewer than 6 levels).
MAX_JSON_DEPTH = 64

#: A JSON string, escapes included (the "unrolled loop" form: linear, no backtracking).
_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"')
_NOT_BRACKET = re.compile(r"[^\[\]{}]+")


def json_depth(text: str, *, at_least: int = 0) -> int:
    """Deepest nesting of arrays and objects in JSON ``text`` (0 for a scalar).

    Brackets inside strings do not count. Without enough opening brackets to exceed
    ``at_least`` the text is not scanned and the count of opening brackets is returned
    (an upper bound). Invalid JSON gives some number; the decoder refuses it afterwards.
    """
    openers = text.count("[") + text.count("{")
    if openers <= at_least:
        return openers
    brackets = _NOT_BRACKET.sub("", _STRING.sub("", text)).encode("ascii")
    if not brackets:
        return 0
    codes = np.frombuffer(brackets, dtype=np.uint8)
    steps = np.where((codes == ord("[")) | (codes == ord("{")), 1, -1).astype(np.int32)
    return int(np.cumsum(steps).max())


def refuse_unsafe(problem: UnsafeText | None) -> None:
    if problem is not None:
        raise InvalidInput(problem.problem, field=problem.field, code="invalid_text")


class JSONParser(parsers.JSONParser):
    """DRF's JSON parser with a depth limit and the text check."""

    def parse(self, stream, media_type=None, parser_context=None) -> Any:
        encoding = parsers.get_encoding(parser_context or {})
        raw = stream.read() if stream is not None else b""
        try:
            text = raw.decode(encoding)
        except (UnicodeDecodeError, LookupError) as exc:
            raise ParseError(f"JSON parse error - the body is not valid {encoding}.") from exc
        if json_depth(text, at_least=MAX_JSON_DEPTH) > MAX_JSON_DEPTH:
            raise ParseError(
                f"JSON nested too deeply: at most {MAX_JSON_DEPTH} levels of arrays and objects."
            )
        try:
            data = json.loads(text, parse_constant=strict_constant if self.strict else None)
        except ValueError as exc:
            raise ParseError(f"JSON parse error - {exc}") from None
        if may_hold_unsafe_json(text):
            refuse_unsafe(find_unsafe_text(data))
        return data


class FormParser(parsers.FormParser):
    """DRF's form parser with the text check on every field name and value."""

    def parse(self, stream, media_type=None, parser_context=None) -> Any:
        data = super().parse(stream, media_type, parser_context)
        refuse_unsafe(find_unsafe_form(data.lists()))
        return data


class MultiPartParser(parsers.MultiPartParser):
    """DRF's multipart parser with the text check on field names, values and file names."""

    def parse(self, stream, media_type=None, parser_context=None) -> Any:
        result = super().parse(stream, media_type, parser_context)
        files = ((name, f.name or "") for name, fs in result.files.lists() for f in fs)
        refuse_unsafe(find_unsafe_form(result.data.lists(), files))
        return result


__all__ = ["MAX_JSON_DEPTH", "FormParser", "JSONParser", "MultiPartParser", "json_depth"]
