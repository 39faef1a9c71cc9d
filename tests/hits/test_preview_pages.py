"""The preview page offers only what the worker can still do."""

from __future__ import annotations

import re

import pytest
from django.test import Client
from django.utils import timezone

from hits.models import Assignment
from tests.hits.factories import AssignmentFactory, HITFactory

pytestmark = pytest.mark.django_db


@pytest.fixture
def web(worker) -> Client:
    client = Client()
    client.force_login(worker)
    return client


def test_a_fresh_hit_can_be_accepted_from_its_preview(web):
    hit = HITFactory()
    page = web.get(f"/hits/{hit.pk}/").content.decode()
    assert 'id="hit-accept"' in page


@pytest.mark.parametrize("status", ["submitted", "returned", "expired"])
def test_a_hit_done_before_is_previewed_without_an_accept_button(web, worker, status):
    first = AssignmentFactory(worker=worker)
    done = {"answer": {"value": "yes"}, "submitted_at": timezone.now()}
    Assignment.objects.filter(pk=first.pk).update(
        status=status, **(done if status == "submitted" else {})
    )
    response = web.get(f"/hits/{first.hit_id}/")
    page = response.content.decode()
    assert response.status_code == 200
    assert "already worked on this HIT" in page
    assert 'id="hit-accept"' not in page
    assert "Back to the HIT list" in page


@pytest.mark.parametrize("status", ["submitted", "approved", "rejected"])
def test_a_finished_assignment_is_shown_read_only_with_its_status_once(web, worker, status):
    a = AssignmentFactory(worker=worker)
    Assignment.objects.filter(pk=a.pk).update(
        status=status, answer={"value": "yes"}, submitted_at=timezone.now(), feedback="Careful"
    )
    response = web.get(f"/hits/assignments/{a.pk}/")
    page = response.content.decode()
    assert response.status_code == 200
    assert page.count(f"This assignment is <strong>{status}</strong>") == 1
    assert f"This assignment is {status}." not in page  # no second, message-bar copy
    assert 'id="hit-submit"' not in page and 'id="hit-return"' not in page
    if status == "rejected":
        assert "Requester's note: Careful" in page


def test_an_accepted_assignment_can_still_be_submitted(web, worker):
    a = AssignmentFactory(worker=worker)
    page = web.get(f"/hits/assignments/{a.pk}/").content.decode()
    assert re.search(r'id="hit-submit" class="button"\s*>', page)  # enabled
