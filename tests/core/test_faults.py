"""Faults give 503s with ``Retry-After`` or a working answer, never a 500 (issue 9,
defects 5 and 6).

- Redis: the test starts its own ``redis-server`` on a free port, makes it the cache, kills
  it and starts it again: the throttles fail open, what needs the cache is a 503, the
  log-in page works and its protection (django-axes, in the database) stays closed, and
  everything is back to normal without restarting Django.
- PostgreSQL: a persistent connection's backend terminated from another connection; with
  ``CONN_HEALTH_CHECKS`` the next request reconnects (only with ``DATABASE_URL``).
- Any database error meaning "unreachable" is a 503 on the API and on pages.
"""

from __future__ import annotations

import io
import os
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest
from django.db import OperationalError
from django.test import override_settings

from crowdplatform.core.outages import RETRY_AFTER_SECONDS
from tests.labels.factories import label_request, platform_group

REDIS_SERVER = shutil.which("redis-server")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class RedisServer:
    """A throw-away ``redis-server`` on ``port`` (no persistence), started and killed by
    the test."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.process: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        return f"redis://127.0.0.1:{self.port}/0"

    def start(self) -> None:
        import redis

        assert REDIS_SERVER is not None
        self.process = subprocess.Popen(
            [REDIS_SERVER, "--port", str(self.port), "--save", "", "--appendonly", "no"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        client = redis.Redis(port=self.port, socket_connect_timeout=0.5)
        for _ in range(100):
            try:
                client.ping()
                return
            except redis.exceptions.ConnectionError:
                time.sleep(0.05)
        raise RuntimeError(f"redis-server did not start on port {self.port}")

    def kill(self) -> None:
        if self.process is not None:
            self.process.kill()
            self.process.wait(timeout=10)
            self.process = None

    def stored_keys(self) -> list[bytes]:
        import redis

        return list(redis.Redis(port=self.port).keys("*"))


@pytest.fixture
def redis_cache() -> Iterator[RedisServer]:
    """A Redis of this test's own, configured as the cache (and so the throttles' store)."""
    if REDIS_SERVER is None:
        pytest.skip("redis-server is not installed")
    server = RedisServer(_free_port())
    server.start()
    caches = {
        "default": {
            "BACKEND": "django.core.cache.backends.redis.RedisCache",
            "LOCATION": server.url,
            "KEY_PREFIX": "faults",
            "OPTIONS": {"socket_connect_timeout": 1, "socket_timeout": 1},
        }
    }
    try:
        with override_settings(CACHES=caches):
            yield server
    finally:
        server.kill()


def _not_a_500(response, what: str) -> None:
    assert response.status_code < 500 or response.status_code == 503, (what, response.content)
    if response.status_code == 503:
        assert response["Retry-After"] == str(RETRY_AFTER_SECONDS), what


@pytest.mark.django_db
def test_redis_down_gives_503s_or_answers_then_recovers_without_a_restart(
    redis_cache, robot, robot_api, anon_client, client, settings, worker, password
):
    settings.LOGIN_FAILURE_LIMIT = 2
    label = label_request(robot[0], platform_group("stiffness"))
    detail = f"/api/v1/label-requests/{label.pk}/"

    # Redis up: the throttles count there, the label's ETA reads c_m from the cache.
    assert robot_api.get("/api/v1/me/").status_code == 200
    assert robot_api.get(detail).status_code == 200
    assert any(b"throttle" in key for key in redis_cache.stored_keys())

    redis_cache.kill()
    me = robot_api.get("/api/v1/me/")
    assert me.status_code == 200, me.content  # the throttle failed open
    assert anon_client.get("/api/v1/label-requests/").status_code == 401  # so did anon's
    needs_cache = robot_api.get(detail)
    assert needs_cache.status_code == 503, needs_cache.content
    assert needs_cache["Retry-After"] == str(RETRY_AFTER_SECONDS)
    assert needs_cache.json()["code"] == "unavailable"
    for path in ("/api/v1/label-requests/", "/api/v1/campaigns/", "/api/v1/images/"):
        _not_a_500(robot_api.get(path), path)

    # The log-in page works, and its protection (axes, in the database) still locks.
    assert client.get("/accounts/login/").status_code == 200
    for _ in range(settings.LOGIN_FAILURE_LIMIT):
        wrong = client.post("/accounts/login/", {"username": "alice", "password": "wrong"})
        _not_a_500(wrong, "a failed log-in")
    from axes.models import AccessAttempt

    assert AccessAttempt.objects.filter(username="alice").exists()
    locked = client.post("/accounts/login/", {"username": "alice", "password": password})
    _not_a_500(locked, "a locked log-in")
    assert "_auth_user_id" not in client.session

    # Redis back on the same port: same process, same settings, back to normal.
    redis_cache.start()
    assert robot_api.get(detail).status_code == 200
    assert robot_api.get("/api/v1/me/").status_code == 200
    assert any(b"throttle" in key for key in redis_cache.stored_keys())


# --- the database --------------------------------------------------------------------------


@pytest.mark.django_db
def test_an_unreachable_database_is_a_503_with_retry_after(robot_api, monkeypatch):
    import crowdplatform.accounts.views as account_views

    def unreachable(request):
        raise OperationalError("server closed the connection unexpectedly")

    assert robot_api.get("/api/v1/me/").status_code == 200
    monkeypatch.setattr(account_views, "robot_client_of", unreachable)
    response = robot_api.get("/api/v1/me/")
    assert response.status_code == 503
    assert response["Retry-After"] == str(RETRY_AFTER_SECONDS)
    assert response.json()["code"] == "unavailable"


@pytest.mark.django_db
def test_a_page_is_a_503_with_retry_after_when_the_database_is_unreachable(client, monkeypatch):
    from django.contrib.auth import views as auth_views

    def unreachable(*args, **kwargs):
        raise OperationalError("could not connect to server")

    monkeypatch.setattr(auth_views.LoginView, "get", unreachable)
    response = client.get("/accounts/login/")
    assert response.status_code == 503
    assert response["Retry-After"] == str(RETRY_AFTER_SECONDS)
    assert b"try again" in response.content


def test_production_settings_check_connections_before_reuse():
    """``DATABASE_URL`` configurations keep connections 60 s and health-check them."""
    env = {**os.environ, "DATABASE_URL": "postgres://u:p@db.example:5432/app"}
    code = (
        "from crowdplatform import settings as s; d = s.DATABASES['default']; "
        "print(d['CONN_MAX_AGE'], d['CONN_HEALTH_CHECKS'])"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert run.stdout.split() == ["60", "True"]


def _wsgi_get(path: str, **headers: str) -> tuple[int, bytes]:
    """GET through the real WSGI handler, so request_started/finished run the connection
    housekeeping (Django's test client switches it off)."""
    from django.core.handlers.wsgi import WSGIHandler

    environ = {
        "REQUEST_METHOD": "GET",
        "PATH_INFO": path,
        "QUERY_STRING": "",
        "SERVER_NAME": "testserver",
        "SERVER_PORT": "80",
        "SERVER_PROTOCOL": "HTTP/1.1",
        "wsgi.url_scheme": "http",
        "wsgi.input": io.BytesIO(b""),
        "wsgi.errors": io.StringIO(),
        "wsgi.version": (1, 0),
        "wsgi.multithread": False,
        "wsgi.multiprocess": False,
        "wsgi.run_once": False,
        **{f"HTTP_{k.upper()}": v for k, v in headers.items()},
    }
    status: list[str] = []
    body = WSGIHandler()(environ, lambda s, h, exc_info=None: status.append(s))
    try:
        content = b"".join(body)
    finally:
        body.close()
    return int(status[0].split()[0]), content


def _terminate_backend_of(connection) -> None:
    from django.db import connections

    with connection.cursor() as cursor:
        cursor.execute("SELECT pg_backend_pid()")
        (pid,) = cursor.fetchone()
    other = connections.create_connection("default")
    try:
        with other.cursor() as cursor:
            cursor.execute("SELECT pg_terminate_backend(%s)", [pid])
            assert cursor.fetchone() == (True,)
    finally:
        other.close()


@pytest.mark.slow
@pytest.mark.postgres
@pytest.mark.skipif(not os.environ.get("DATABASE_URL"), reason="needs PostgreSQL (DATABASE_URL)")
@pytest.mark.django_db(transaction=True)
@pytest.mark.parametrize("health_checks", [True, False], ids=["health-checks", "no-checks"])
def test_a_terminated_backend_is_not_a_500(robot, health_checks, settings):
    """With health checks (the settings' choice) the next request reconnects and works;
    without them it is a 503 with Retry-After, and the one after that works."""
    from django.db import connection

    auth = {"AUTHORIZATION": f"Token {robot[1]}"}
    saved = dict(connection.settings_dict)
    connection.close()
    connection.settings_dict["CONN_MAX_AGE"] = 60  # the settings' value; tests may lower it
    connection.settings_dict["CONN_HEALTH_CHECKS"] = health_checks
    try:
        assert _wsgi_get("/api/v1/me/", **auth)[0] == 200
        assert connection.connection is not None  # kept for the next request
        _terminate_backend_of(connection)
        status, content = _wsgi_get("/api/v1/me/", **auth)
        if health_checks:
            assert status == 200, content
        else:
            assert status == 503, content
            assert _wsgi_get("/api/v1/me/", **auth)[0] == 200
    finally:
        connection.close()
        connection.settings_dict.update(saved)
