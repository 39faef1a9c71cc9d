"""The results CSV never hands a spreadsheet a formula: a text cell starting with =, +, -,
@, a tab or a carriage return gets a leading quote (as in the demonstrations export);
other cells and the JSON export are as they were."""

from __future__ import annotations

import csv
import io
import json

import pytest
from django.test import Client
from django.utils import timezone

from hits.exports import FORMULA_STARTS, spreadsheet_safe
from hits.models import Assignment
from tests.factories import UserFactory
from tests.hits.factories import AssignmentFactory, CampaignFactory, HITFactory

pytestmark = pytest.mark.django_db

RISKY = ["=HYPERLINK(1)", "+1+1", "-2+3", "@SUM(A1)", "\tcmd", "\rcmd"]


@pytest.mark.parametrize("text", RISKY)
def test_risky_text_gets_a_leading_quote(text):
    assert text.startswith(FORMULA_STARTS)
    assert spreadsheet_safe(text) == "'" + text


@pytest.mark.parametrize("value", ["plain", "", "a=b", "'quoted", 12, None, True])
def test_other_values_pass_unchanged(value):
    assert spreadsheet_safe(value) == value


def export(requester, campaign, kind: str) -> bytes:
    desk = Client()
    desk.force_login(requester)
    response = desk.post(
        "/admin/hits/campaign/",
        {"action": kind, "_selected_action": [campaign.pk], "index": 0},
    )
    assert response.status_code == 200
    return response.content


def test_the_results_csv_escapes_every_risky_cell(requester):
    campaign = CampaignFactory(owner_user=requester, title="=HYPERLINK(evil)")
    worker = UserFactory(username="@sum")
    AssignmentFactory(
        hit=HITFactory(campaign=campaign),
        worker=worker,
        status=Assignment.Status.REJECTED,
        answer={"value": "no", "comment": "=1+1"},
        submitted_at=timezone.now(),
        feedback="-2+3 is not an answer",
    )
    [row] = list(
        csv.DictReader(io.StringIO(export(requester, campaign, "export_results_csv").decode()))
    )
    assert row["campaign"] == "'=HYPERLINK(evil)"
    assert row["worker"] == "'@sum"
    assert row["feedback"] == "'-2+3 is not an answer"
    # untouched: plain text, numbers, JSON (an object cell starts with "{")
    assert row["status"] == "rejected" and row["kind"] == "yesno"
    assert row["worker_id"] == str(worker.pk)
    assert json.loads(row["answer"]) == {"value": "no", "comment": "=1+1"}
    for value in row.values():
        assert not value.startswith(FORMULA_STARTS), row

    [data] = json.loads(export(requester, campaign, "export_results_json"))
    assert data["campaign"] == "=HYPERLINK(evil)" and data["worker"] == "@sum"  # JSON is data
