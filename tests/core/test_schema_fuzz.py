"""Schemathesis fuzzes every operation of the OpenAPI schema in-process: no input makes
the API answer 500. Bounded (a few examples per operation); skipped unless schemathesis is
installed (it is not a dependency yet)."""

from __future__ import annotations

import pytest

schemathesis = pytest.importorskip("schemathesis")

from django.test import Client  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402
from schemathesis.checks import not_a_server_error  # noqa: E402

from tests.tilegame.game_factories import playable_group  # noqa: E402

pytestmark = pytest.mark.django_db


def _schema():
    from crowdplatform.wsgi import application

    return schemathesis.openapi.from_wsgi("/api/schema/?format=json", application)


schema = _schema()


CSRF = "qa" * 16  # any 32 alphanumerics: the cookie and the header only have to agree


@pytest.fixture
def _keep_test_connection():
    """Schemathesis calls the WSGI application directly, and Django closes the database
    connection at the start and end of each request; inside a test that connection holds
    the test's transaction (PostgreSQL), so, like Django's test client, keep it open."""
    from django.core.signals import request_finished, request_started
    from django.db import close_old_connections

    request_started.disconnect(close_old_connections)
    request_finished.disconnect(close_old_connections)
    yield
    request_started.connect(close_old_connections)
    request_finished.connect(close_old_connections)


@pytest.fixture
def fuzz_world(settings, tmp_path, robot, worker, _keep_test_connection):
    settings.MEDIA_ROOT = tmp_path / "media"
    settings.TILEGAME_IMAGES_PER_ATTRIBUTE = 2
    settings.PASSWORD_HASHERS = ["django.contrib.auth.hashers.MD5PasswordHasher"]
    robot[0].verified = True
    robot[0].save(update_fields=["verified"])
    playable_group(robot[0], per_attribute=2, requests=1)
    browser = Client()
    browser.force_login(worker)
    session = browser.cookies["sessionid"].value
    return {
        "robot": {"Authorization": f"Token {robot[1]}"},
        "worker": {"X-CSRFToken": CSRF},
        "worker_cookies": {"sessionid": session, "csrftoken": CSRF},
    }


@schema.parametrize()
@settings(
    max_examples=5,
    deadline=None,
    suppress_health_check=list(HealthCheck),
    derandomize=True,
)
def test_no_input_makes_the_api_fail(case, fuzz_world):
    """Game operations as a signed-in player (session + CSRF), the rest as a robot."""
    caller = "worker" if case.path.startswith("/api/v1/game/") else "robot"
    if caller == "worker":
        case.cookies = {**(case.cookies or {}), **fuzz_world["worker_cookies"]}
    case.call_and_validate(headers=fuzz_world[caller], checks=[not_a_server_error])
