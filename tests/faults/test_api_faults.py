"""The API served by real gunicorn workers (``DJANGO_ENV=production``) under faults: Redis
stopped is a 503 with ``Retry-After`` where the cache is needed and a normal answer where
it is not, and everything recovers when Redis returns, without a restart; PostgreSQL
backends terminated under the app's persistent connections cost no 500 (issue 9).
"""

from __future__ import annotations

import secrets
from collections.abc import Iterator

import pytest
import requests

from crowdplatform.core.outages import RETRY_AFTER_SECONDS
from tests.factories import robot_with_token
from tests.faults.stack import (
    RedisServer,
    Service,
    backend_pid,
    base_env,
    free_port,
    gunicorn,
    terminate_backends,
    wait_for,
)
from tests.labels.factories import label_request, platform_group

pytestmark = pytest.mark.django_db(transaction=True)


class App:
    def __init__(self, service: Service, port: int, redis: RedisServer) -> None:
        self.service = service
        self.base = f"http://127.0.0.1:{port}"
        self.redis = redis
        self.http = requests.Session()

    def get(self, path: str, token: str) -> requests.Response:
        return self.http.get(
            self.base + path, headers={"Authorization": f"Token {token}"}, timeout=20
        )


@pytest.fixture(scope="module")
def app(django_db_setup, tmp_path_factory) -> Iterator[App]:
    """gunicorn (2 sync workers, production settings) on the test database and a Redis of
    its own, shared by the tests of this module (each leaves both running)."""
    tmp_path = tmp_path_factory.mktemp("app")
    redis = RedisServer()
    redis.start()
    port = free_port()
    env = base_env(
        redis_url=redis.url,
        var_dir=tmp_path,
        DJANGO_ENV="production",
        DJANGO_SECRET_KEY=secrets.token_urlsafe(48),
        DJANGO_ALLOWED_HOSTS="127.0.0.1",
        DJANGO_SECURE_SSL_REDIRECT="0",
    )
    service = gunicorn(env, tmp_path / "gunicorn.log", port, workers=2)
    service.start()
    app = App(service, port, redis)

    def answers() -> bool:
        try:
            return app.http.get(app.base + "/healthz", timeout=15).status_code == 200
        except requests.RequestException:
            return False

    assert wait_for(answers, timeout=30) is not None, service.tail()
    try:
        yield app
    finally:
        service.stop()
        redis.stop()


def _is_a_503_with_retry_after(response: requests.Response) -> None:
    assert response.status_code == 503, response.text[:300]
    assert response.headers["Retry-After"] == str(RETRY_AFTER_SECONDS)
    assert response.json()["code"] == "unavailable"


def test_redis_stopped_is_a_503_with_retry_after_then_recovers_without_a_restart(app):
    client, token = robot_with_token(name="robot-redis")
    label = label_request(client, platform_group("stiffness"))
    detail = f"/api/v1/label-requests/{label.pk}/"
    assert app.get(detail, token).status_code == 200  # its ETA reads c_m from the cache
    assert app.get("/api/v1/me/", token).status_code == 200

    app.redis.stop()
    for _ in range(4):  # both gunicorn workers
        _is_a_503_with_retry_after(app.get(detail, token))
        me = app.get("/api/v1/me/", token)
        assert me.status_code == 200, me.text[:300]  # the throttle fails open
    for path in ("/api/v1/label-requests/", "/api/v1/campaigns/", "/api/v1/images/"):
        response = app.get(path, token)
        assert response.status_code in (200, 503), (path, response.text[:300])
        if response.status_code == 503:
            _is_a_503_with_retry_after(response)

    app.redis.start()  # same address, empty; the gunicorn workers were not restarted
    for _ in range(4):
        assert app.get(detail, token).status_code == 200
        assert app.get("/api/v1/me/", token).status_code == 200
    assert app.service.process is not None and app.service.process.poll() is None


def test_terminated_backends_cost_no_500(app):
    client, token = robot_with_token(name="robot-pg")
    label = label_request(client, platform_group("stiffness"))
    paths = ["/api/v1/me/", f"/api/v1/label-requests/{label.pk}/", "/api/v1/label-requests/"]
    for _ in range(4):  # every gunicorn worker keeps a connection (CONN_MAX_AGE)
        for path in paths:
            assert app.get(path, token).status_code == 200, path

    ours = backend_pid()
    for _ in range(3):
        assert terminate_backends(spare=ours) >= 1, "the app's connections were there"
        codes = [app.get(path, token).status_code for _ in range(4) for path in paths]
        # CONN_HEALTH_CHECKS: each worker finds its connection dead and reconnects
        assert codes == [200] * len(codes), codes
