"""Result exports for requesters (admin actions): CSV and JSON files of assignments.

Every text cell of a CSV export goes through :func:`spreadsheet_safe`, so a worker's
answer or a title starting with ``=`` is shown as text, never run as a formula (CSV
injection); the demonstrations export (:mod:`hits.datasets`) uses the same helper.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterable
from typing import Any

from django.core.serializers.json import DjangoJSONEncoder
from django.db.models import QuerySet
from django.http import HttpResponse
from django.utils import timezone

from .models import Assignment

#: First characters that make a spreadsheet read a cell as a formula (OWASP, CSV injection).
FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")


def spreadsheet_safe(value: Any) -> Any:
    """Text a spreadsheet will not run as a formula: a leading ``'`` before a risky first
    character (spreadsheets hide it and show the text). Non-text values pass unchanged."""
    if isinstance(value, str) and value.startswith(FORMULA_STARTS):
        return "'" + value
    return value


EXPORTED_STATUSES = ("submitted", "approved", "rejected")
COLUMNS = [
    "campaign_id",
    "campaign",
    "kind",
    "hit_id",
    "is_gold",
    "payload",
    "assignment_id",
    "worker_id",
    "worker",
    "status",
    "answer",
    "gold_correct",
    "accepted_at",
    "submitted_at",
    "reviewed_at",
    "feedback",
]


def export_rows(assignments: QuerySet[Assignment]) -> Iterable[dict[str, Any]]:
    """One row per submitted, approved or rejected assignment (JSON fields as objects)."""
    queryset = (
        assignments.filter(status__in=EXPORTED_STATUSES)
        .select_related("hit__campaign", "worker", "gold_result")
        .order_by("hit__campaign_id", "hit_id", "id")
    )
    for a in queryset.iterator(chunk_size=500):
        gold = getattr(a, "gold_result", None) if a.hit.is_gold else None
        yield {
            "campaign_id": a.hit.campaign_id,
            "campaign": a.hit.campaign.title,
            "kind": a.hit.campaign.kind,
            "hit_id": a.hit_id,
            "is_gold": a.hit.is_gold,
            "payload": a.hit.payload,
            "assignment_id": a.pk,
            "worker_id": a.worker_id,
            "worker": a.worker.get_username(),
            "status": a.status,
            "answer": a.answer,
            "gold_correct": None if gold is None else gold.correct,
            "accepted_at": a.accepted_at,
            "submitted_at": a.submitted_at,
            "reviewed_at": a.reviewed_at,
            "feedback": a.feedback,
        }


def _filename(stem: str, ext: str) -> str:
    return f"{stem}-{timezone.now():%Y%m%d-%H%M%S}.{ext}"


def download(body: str, stem: str, ext: str, content_type: str) -> HttpResponse:
    """An attachment response named ``<stem>-<timestamp>.<ext>``."""
    response = HttpResponse(body, content_type=f"{content_type}; charset=utf-8")
    response["Content-Disposition"] = f'attachment; filename="{_filename(stem, ext)}"'
    return response


def export_csv(assignments: QuerySet[Assignment], *, stem: str = "results") -> HttpResponse:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS)
    writer.writeheader()
    for row in export_rows(assignments):
        for key in ("payload", "answer"):
            row[key] = json.dumps(row[key], separators=(",", ":"), ensure_ascii=False)
        for key in ("accepted_at", "submitted_at", "reviewed_at"):
            row[key] = row[key].isoformat() if row[key] else ""
        writer.writerow({key: spreadsheet_safe(value) for key, value in row.items()})
    return download(buffer.getvalue(), stem, "csv", "text/csv")


def export_json(assignments: QuerySet[Assignment], *, stem: str = "results") -> HttpResponse:
    body = json.dumps(list(export_rows(assignments)), cls=DjangoJSONEncoder, ensure_ascii=False)
    return download(body, stem, "json", "application/json")
