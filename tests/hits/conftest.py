"""Fixtures of the HIT machinery's tests: the test-only yes/no kind and its template."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.hits.kinds_for_tests import ensure_registered

TEMPLATES_DIR = Path(__file__).parent / "templates"


@pytest.fixture(autouse=True)
def _yesno_kind(settings):
    """Register the yes/no kind and make its template findable; hash test passwords fast
    (factories create many users)."""
    ensure_registered()
    settings.PASSWORD_HASHERS = ["django.contrib.auth.hashers.MD5PasswordHasher"]
    templates = [dict(t) for t in settings.TEMPLATES]
    templates[0]["DIRS"] = [*templates[0]["DIRS"], TEMPLATES_DIR]
    settings.TEMPLATES = templates


@pytest.fixture
def requester(db):
    from tests.hits.factories import requester_user

    return requester_user("rita")


@pytest.fixture
def other_requester(db):
    from tests.hits.factories import requester_user

    return requester_user("oscar")
