"""Demo accounts shared by every app's demo content (see the load_demo command)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

from django.conf import settings
from django.contrib.auth import get_user_model

from crowdplatform.accounts.models import RobotClient, WorkerProfile
from crowdplatform.accounts.selectors import token_lookup
from crowdplatform.accounts.services import (
    requester_group_ensure,
    robot_client_create,
    robot_token_issue,
)

# Demo-only credentials for the embedded development database; load_demo refuses to
# run in production without --force.
DEMO_REQUESTER_PASSWORD = "requester-demo-2026"  # noqa: S105
DEMO_WORKER_PASSWORD = "worker-demo-2026"  # noqa: S105
DEMO_ROBOT_NAME = "demo-robot"


@dataclass
class DemoContext:
    requester: Any
    worker: Any
    robot_client: RobotClient
    robot_token: str
    stdout: Any
    requester_password: str = DEMO_REQUESTER_PASSWORD
    worker_password: str = DEMO_WORKER_PASSWORD
    port: str = field(default_factory=lambda: os.environ.get("PORT", "8000"))

    def say(self, message: str) -> None:
        self.stdout.write(message)


def _user(username: str, password: str, *, staff: bool, display_name: str):
    user_model = get_user_model()
    user, created = user_model.objects.get_or_create(
        username=username, defaults={"is_staff": staff}
    )
    if created:
        user.set_password(password)
        user.save(update_fields=["password"])
    WorkerProfile.objects.get_or_create(user=user, defaults={"display_name": display_name})
    return user


def _demo_token(client: RobotClient) -> str:
    """The demo token is kept in var/ so each run can print the same, still valid, token."""
    path = settings.VAR_DIR / "demo_robot_token.txt"
    if path.exists():
        raw = path.read_text().strip()
        token = token_lookup(raw=raw)
        if token is not None and token.client_id == client.pk:
            return raw
    raw = robot_token_issue(client=client, label="demo")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(raw + "\n")
    return raw


def demo_accounts_ensure(*, stdout) -> DemoContext:
    requester = _user("requester", DEMO_REQUESTER_PASSWORD, staff=True, display_name="Requester")
    requester.groups.add(requester_group_ensure())
    worker = _user("worker", DEMO_WORKER_PASSWORD, staff=False, display_name="Demo Worker")
    client = RobotClient.objects.filter(name=DEMO_ROBOT_NAME).first()
    if client is None:
        client, raw = robot_client_create(name=DEMO_ROBOT_NAME, owner=requester, verified=True)
        path = settings.VAR_DIR / "demo_robot_token.txt"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(raw + "\n")
    token = _demo_token(client)
    return DemoContext(
        requester=requester, worker=worker, robot_client=client, robot_token=token, stdout=stdout
    )
