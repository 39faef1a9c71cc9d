import pytest
from django.test import Client

pytestmark = pytest.mark.django_db


def test_healthz_up(settings):
    response = Client().get("/healthz")
    assert response.status_code == 200
    body = response.json()
    assert body["database"] == "ok"
    assert body["redis"] in {"ok", "not configured"}
    if settings.REDIS_URL:
        assert body["redis"] == "ok"


def test_healthz_reports_503_when_redis_is_down(settings):
    settings.REDIS_URL = "redis://127.0.0.1:1/0"  # nothing listens on port 1
    response = Client().get("/healthz")
    assert response.status_code == 503
    body = response.json()
    assert body["status"] == "unavailable"
    assert body["redis"].startswith("error")
    assert body["database"] == "ok"


def test_healthz_reports_503_when_the_database_is_down(monkeypatch):
    from django.db import OperationalError

    from crowdplatform import health

    class DeadConnection:
        def cursor(self):
            raise OperationalError("connection refused")

    monkeypatch.setattr(health, "connection", DeadConnection())
    response = Client().get("/healthz")
    assert response.status_code == 503
    assert response.json()["database"] == "error: OperationalError"
