"""Every response under /api/ is JSON; /api/v1/me/; the OpenAPI schema."""

import pytest
from django.test import Client, override_settings
from django.urls import path

from crowdplatform import urls as root_urls

pytestmark = pytest.mark.django_db


def test_me_for_a_worker(worker_client):
    body = worker_client.get("/api/v1/me/").json()
    assert body["kind"] == "worker"
    assert body["username"] == "alice"
    assert body["is_requester"] is False


def test_unknown_api_url_is_json_404(robot_api):
    response = robot_api.get("/api/v1/no-such-thing/")
    assert response.status_code == 404
    assert response.json() == {"detail": "Not found."}
    response = Client().get("/api/whatever")
    assert response.status_code == 404
    assert response["Content-Type"] == "application/json"


def _boom(request):
    raise RuntimeError("secret internal detail")


urlpatterns = [path("api/v1/boom/", _boom), *root_urls.urlpatterns]


@override_settings(ROOT_URLCONF=__name__, DEBUG=True)
def test_server_error_is_json_500_without_traceback():
    browser = Client(raise_request_exception=False)
    response = browser.get("/api/v1/boom/")
    assert response.status_code == 500
    assert response.json() == {"detail": "Internal server error."}
    assert b"secret internal detail" not in response.content
    assert b"Traceback" not in response.content


def test_schema_and_docs_are_served(anon_client):
    schema = anon_client.get("/api/schema/", HTTP_ACCEPT="application/vnd.oai.openapi+json")
    assert schema.status_code == 200
    assert "/api/v1/me/" in schema.json()["paths"]
    assert anon_client.get("/api/docs/").status_code == 200


def test_schema_validates_without_warnings():
    from django.core.management import call_command

    call_command("spectacular", "--validate", "--fail-on-warn", "--file", "/dev/null")


def test_list_endpoints_use_pagination_and_throttling_defaults(settings):
    rf = settings.REST_FRAMEWORK
    assert rf["DEFAULT_PAGINATION_CLASS"] == "crowdplatform.core.api.Pagination"
    assert rf["DEFAULT_THROTTLE_RATES"]["anon"]


def test_clients_over_their_rate_get_429(robot_api):
    from rest_framework.settings import api_settings
    from rest_framework.throttling import UserRateThrottle

    UserRateThrottle.THROTTLE_RATES = {**api_settings.DEFAULT_THROTTLE_RATES, "robot": "3/min"}
    try:
        codes = [robot_api.get("/api/v1/me/").status_code for _ in range(5)]
    finally:
        UserRateThrottle.THROTTLE_RATES = api_settings.DEFAULT_THROTTLE_RATES
    assert codes == [200, 200, 200, 429, 429]


def test_each_robot_has_its_own_throttle_bucket_apart_from_its_owner(db):
    """Two robots of one owner, and the owner's browser, never share a bucket."""
    from rest_framework.settings import api_settings
    from rest_framework.test import APIClient
    from rest_framework.throttling import UserRateThrottle

    from crowdplatform.accounts.services import robot_client_create
    from tests.factories import UserFactory

    owner = UserFactory(username="owner")
    clients = []
    for name in ("robot-one", "robot-two"):
        client = APIClient()
        _, raw = robot_client_create(name=name, owner=owner)
        client.credentials(HTTP_AUTHORIZATION=f"Token {raw}")
        clients.append(client)
    browser = APIClient()
    browser.force_login(owner)
    rates = {**api_settings.DEFAULT_THROTTLE_RATES, "robot": "2/min", "user": "2/min"}
    UserRateThrottle.THROTTLE_RATES = rates
    try:
        first = [clients[0].get("/api/v1/me/").status_code for _ in range(3)]
        second = [clients[1].get("/api/v1/me/").status_code for _ in range(2)]
        own = [browser.get("/api/v1/me/").status_code for _ in range(2)]
    finally:
        UserRateThrottle.THROTTLE_RATES = api_settings.DEFAULT_THROTTLE_RATES
    assert first == [200, 200, 429]
    assert second == [200, 200] and own == [200, 200]
