"""Bulk HIT upload files (CSV or JSON) -> :class:`~hits.services.HitItem` lists.

Formats (rows are counted from 1, the CSV header not included):

* **JSON**: a list. Each element is either a payload object, or a wrapper
  ``{"payload": {...}, "is_gold": true, "gold_answer": {...}}`` (an object is a wrapper
  when it has a ``payload`` key and no keys other than payload/is_gold/gold_answer).
* **CSV** (UTF-8, header row): with a ``payload`` column, that cell holds the payload as
  JSON; otherwise every column is one payload field, its cell decoded as JSON when it
  parses (``[1, 2]`` -> a list, ``3`` -> a number) and kept as text otherwise; empty
  cells are left out. Optional columns ``is_gold`` (1/true/yes) and ``gold_answer`` (JSON).

Parsing only splits the file; the kind validates each payload (all-or-nothing) in
:func:`hits.services.hits_add`.
"""

from __future__ import annotations

import csv
import io
import json
from typing import Any

from crowdplatform.core.errors import InvalidInput
from crowdplatform.core.parsers import MAX_JSON_DEPTH, json_depth
from crowdplatform.core.text import find_unsafe_text

from .services import HitItem

MAX_BYTES = 5 * 1024 * 1024
MAX_ROWS = 10_000
META_COLUMNS = ("is_gold", "gold_answer")
WRAPPER_KEYS = {"payload", "is_gold", "gold_answer"}


class UploadError(InvalidInput, ValueError):
    """The file itself cannot be read (not which payload is wrong: the kind says that)."""


def _truthy(value: Any) -> bool:
    if isinstance(value, bool):
        return value
    return str(value).strip().lower() in {"1", "true", "yes", "y", "gold"}


def _json_cell(text: str, *, row: int, column: str) -> Any:
    try:
        return json.loads(text)
    except ValueError:
        raise UploadError(f"row {row}: column {column!r} is not valid JSON") from None


def parse_json(text: str) -> list[HitItem]:
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise UploadError(f"not valid JSON: {exc}") from None
    if not isinstance(data, list):
        raise UploadError("a JSON upload must be a list of payloads")
    items = []
    for element in data:
        if isinstance(element, dict) and "payload" in element and set(element) <= WRAPPER_KEYS:
            items.append(
                HitItem(
                    payload=element["payload"],
                    is_gold=_truthy(element.get("is_gold", False)),
                    gold_answer=element.get("gold_answer"),
                )
            )
        else:
            items.append(HitItem(payload=element))
    return items


def parse_csv(text: str) -> list[HitItem]:
    reader = csv.DictReader(io.StringIO(text))
    if not reader.fieldnames:
        raise UploadError("the CSV file has no header row")
    columns = [c.strip() for c in reader.fieldnames]
    reader.fieldnames = columns
    items = []
    for row_number, row in enumerate(reader, start=1):
        if None in row:
            raise UploadError(f"row {row_number}: more cells than header columns")
        cells = {k: (v or "").strip() for k, v in row.items()}
        if not any(cells.values()):
            continue  # blank line
        if "payload" in cells:
            payload = _json_cell(cells["payload"], row=row_number, column="payload")
        else:
            payload = {}
            for column, text in cells.items():
                if column in META_COLUMNS or text == "":
                    continue
                try:
                    payload[column] = json.loads(text)
                except ValueError:
                    payload[column] = text
        gold_text = cells.get("gold_answer", "")
        items.append(
            HitItem(
                payload=payload,
                is_gold=_truthy(cells.get("is_gold", "")),
                gold_answer=(
                    _json_cell(gold_text, row=row_number, column="gold_answer")
                    if gold_text
                    else None
                ),
            )
        )
    return items


def parse_upload(*, name: str, data: bytes, all_gold: bool = False) -> list[HitItem]:
    """Read an uploaded file into HIT items (JSON by extension or a leading ``[``)."""
    if len(data) > MAX_BYTES:
        raise UploadError(f"the file is larger than {MAX_BYTES // (1024 * 1024)} MB")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise UploadError("the file is not UTF-8 text") from None
    if json_depth(text, at_least=MAX_JSON_DEPTH) > MAX_JSON_DEPTH:
        raise UploadError(f"arrays and objects nested more than {MAX_JSON_DEPTH} levels deep")
    is_json = name.lower().endswith(".json") or text.lstrip().startswith("[")
    items = parse_json(text) if is_json else parse_csv(text)
    for row, item in enumerate(items, start=1):
        unsafe = find_unsafe_text({"payload": item.payload, "gold_answer": item.gold_answer})
        if unsafe is not None:
            raise UploadError(f"row {row}: {unsafe.field} {unsafe.problem}")
    if not items:
        raise UploadError("the file holds no HITs")
    if len(items) > MAX_ROWS:
        raise UploadError(f"at most {MAX_ROWS} HITs per upload (got {len(items)})")
    if all_gold:
        items = [HitItem(payload=i.payload, is_gold=True, gold_answer=i.gold_answer) for i in items]
    return items
