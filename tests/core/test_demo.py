import pytest
from django.core.management import call_command
from rest_framework.test import APIClient

from crowdplatform.accounts.models import RobotClient

pytestmark = pytest.mark.django_db


def test_load_demo_is_idempotent_and_prints_a_working_token(capsys, settings, tmp_path):
    settings.VAR_DIR = tmp_path
    call_command("load_demo")
    first = capsys.readouterr().out
    call_command("load_demo")
    second = capsys.readouterr().out
    token = [line for line in second.splitlines() if "Robot token:" in line][0].split()[-1]
    assert token in first
    assert RobotClient.objects.filter(name="demo-robot").count() == 1
    client = APIClient()
    client.credentials(HTTP_AUTHORIZATION=f"Token {token}")
    assert client.get("/api/v1/me/").json()["robot_client"]["name"] == "demo-robot"
    assert "requester /" in first and "worker /" in first
