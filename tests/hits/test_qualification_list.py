"""The qualification list offers a test only when the worker may take it now, and says when
a retake opens (it used to offer "Take the test" and then refuse)."""

from __future__ import annotations

from datetime import timedelta

import pytest
from django.test import Client
from django.utils import timezone

from hits.models import QualificationQuestion, QualificationScore, QualificationType
from hits.services import qualification_test_grade

pytestmark = pytest.mark.django_db
LIST = "/hits/qualifications/"


@pytest.fixture
def qtype(requester):
    qt = QualificationType.objects.create(
        name="Colours", owner_user=requester, pass_mark=50, retake_delay=timedelta(hours=1)
    )
    QualificationQuestion.objects.create(
        qualification_type=qt, text="Sky?", choices=["red", "blue"], correct_choice=1
    )
    return qt


@pytest.fixture
def web(worker) -> Client:
    client = Client()
    client.force_login(worker)
    return client


def test_a_new_test_can_be_taken(web, qtype):
    page = web.get(LIST).content.decode()
    assert f'href="/hits/qualifications/{qtype.pk}/">Take the test' in page


def test_a_failed_test_says_when_it_can_be_retaken(web, worker, qtype):
    qualification_test_grade(qualification_type=qtype, worker=worker, choices={})
    page = web.get(LIST).content.decode()
    assert f"/hits/qualifications/{qtype.pk}/" not in page
    assert "You can retake “Colours” after" in page


def test_once_the_delay_is_over_the_retake_is_offered(web, worker, qtype):
    qualification_test_grade(qualification_type=qtype, worker=worker, choices={})
    QualificationScore.objects.filter(worker=worker).update(
        taken_at=timezone.now() - timedelta(hours=2)
    )
    page = web.get(LIST).content.decode()
    assert f'href="/hits/qualifications/{qtype.pk}/">Retake the test' in page


def test_one_attempt_only_says_so(web, worker, qtype):
    qtype.retake_delay = None
    qtype.save()
    qualification_test_grade(qualification_type=qtype, worker=worker, choices={})
    page = web.get(LIST).content.decode()
    assert "“Colours” cannot be retaken." in page
    assert f"/hits/qualifications/{qtype.pk}/" not in page
