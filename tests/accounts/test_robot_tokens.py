"""Robot clients authenticate with hashed, revocable tokens."""

import pytest
from django.core.management import call_command
from rest_framework.test import APIClient

from crowdplatform.accounts.models import RobotClient, RobotToken, hash_token
from crowdplatform.accounts.services import robot_token_revoke

pytestmark = pytest.mark.django_db


def api(token: str) -> APIClient:
    client = APIClient()
    client.credentials(HTTP_AUTHORIZATION=f"Token {token}")
    return client


def test_valid_token_is_a_robot_client_and_records_last_use(robot):
    client, raw = robot
    response = api(raw).get("/api/v1/me/")
    assert response.status_code == 200
    body = response.json()
    assert body["kind"] == "robot_client"
    assert body["robot_client"] == {"id": client.pk, "name": "robot-a", "verified": False}
    assert RobotToken.objects.get(client=client).last_used_at is not None


def test_token_is_stored_hashed_only(robot):
    client, raw = robot
    token = RobotToken.objects.get(client=client)
    assert token.key_hash == hash_token(raw)
    assert raw not in {token.key_hash, token.prefix, token.label}


def test_revoked_token_is_refused(robot):
    client, raw = robot
    robot_token_revoke(token=RobotToken.objects.get(client=client))
    response = api(raw).get("/api/v1/me/")
    assert response.status_code == 401
    assert response.json()["detail"] == "Invalid or revoked token."


def test_unknown_token_is_refused():
    response = api("not-a-real-token").get("/api/v1/me/")
    assert response.status_code == 401
    assert response["Content-Type"].startswith("application/json")


def test_missing_token_is_a_json_401_naming_the_scheme():
    response = APIClient().get("/api/v1/me/")
    assert response.status_code == 401
    assert response["WWW-Authenticate"] == "Token"
    assert "credentials were not provided" in response.json()["detail"]


def test_malformed_header_is_refused():
    client = APIClient()
    client.credentials(HTTP_AUTHORIZATION="Token two parts")
    assert client.get("/api/v1/me/").status_code == 401


def test_inactive_client_is_refused(robot):
    client, raw = robot
    RobotClient.objects.filter(pk=client.pk).update(is_active=False)
    assert api(raw).get("/api/v1/me/").status_code == 401


def test_create_robot_client_command_prints_a_working_token_last(capsys):
    call_command("create_robot_client", "arm-1", "--verified")
    lines = capsys.readouterr().out.strip().splitlines()
    token = lines[-1]
    body = api(token).get("/api/v1/me/").json()
    assert body["robot_client"]["name"] == "arm-1"
    assert body["robot_client"]["verified"] is True


def test_create_robot_client_refuses_duplicate_name(robot):
    from django.core.management.base import CommandError

    with pytest.raises(CommandError, match="already exists"):
        call_command("create_robot_client", "robot-a")
