"""Writes for accounts: sign-up, robot clients, tokens, the requesters group."""

from __future__ import annotations

import hashlib
import secrets
import time
from datetime import timedelta

from django.contrib.auth import get_user_model
from django.contrib.auth.models import Group, Permission
from django.db import transaction
from django.utils import timezone

from crowdplatform.accounts.models import RobotClient, RobotToken, WorkerProfile, hash_token

REQUESTERS_GROUP = "requesters"
# Apps whose models requesters manage in the admin.
REQUESTER_APPS = ("hits", "labels", "media", "webhooks", "tilegame", "learning", "jobs")
# Models of other apps that requesters may look at or act on. Not auth.User: like
# Mechanical Turk, a requester knows workers by name and id, never their email address.
REQUESTER_EXTRA = {
    "accounts": (
        "view_robotclient",
        "change_robotclient",
        "view_robottoken",
        "change_robottoken",
    ),
}
LAST_USED_RESOLUTION = timedelta(seconds=60)


def worker_signup(*, username: str, password: str, email: str = "", display_name: str = ""):
    """Create a worker account with its profile (password already validated by the form)."""
    user_model = get_user_model()
    with transaction.atomic():
        user = user_model.objects.create_user(username=username, email=email, password=password)
        WorkerProfile.objects.create(user=user, display_name=display_name)
    return user


def profile_get_or_create(*, user) -> WorkerProfile:
    profile, _ = WorkerProfile.objects.get_or_create(user=user)
    return profile


def requester_group_ensure() -> Group:
    """Create (or refresh) the requesters group with every permission the admin needs."""
    group, _ = Group.objects.get_or_create(name=REQUESTERS_GROUP)
    perms = list(Permission.objects.filter(content_type__app_label__in=REQUESTER_APPS))
    for app_label, codenames in REQUESTER_EXTRA.items():
        perms += list(
            Permission.objects.filter(content_type__app_label=app_label, codename__in=codenames)
        )
    group.permissions.set(perms)
    return group


def requester_create(*, username: str, password: str, email: str = ""):
    """A requester is a staff user in the requesters group."""
    user_model = get_user_model()
    with transaction.atomic():
        user = user_model.objects.create_user(
            username=username, email=email, password=password, is_staff=True
        )
        WorkerProfile.objects.create(user=user)
        user.groups.add(requester_group_ensure())
    return user


def robot_client_create(*, name: str, owner, verified: bool = False) -> tuple[RobotClient, str]:
    """Create a robot client and its first token; the raw token is returned only here."""
    with transaction.atomic():
        client = RobotClient.objects.create(name=name, owner=owner, verified=verified)
        raw = robot_token_issue(client=client, label="initial")
    return client, raw


def robot_token_issue(*, client: RobotClient, label: str = "") -> str:
    """Issue a new token. The caller must show it now: it is never retrievable again."""
    raw = secrets.token_urlsafe(32)
    RobotToken.objects.create(client=client, key_hash=hash_token(raw), prefix=raw[:8], label=label)
    return raw


def robot_token_revoke(*, token: RobotToken) -> None:
    RobotToken.objects.filter(pk=token.pk, revoked_at__isnull=True).update(
        revoked_at=timezone.now()
    )


def robot_token_touch(*, token: RobotToken) -> None:
    """Record use, at most once a minute per token (a single UPDATE, no read-modify-write)."""
    now = timezone.now()
    if token.last_used_at is None or now - token.last_used_at >= LAST_USED_RESOLUTION:
        RobotToken.objects.filter(pk=token.pk).update(last_used_at=now)
        token.last_used_at = now


def robot_webhook_secret_rotate(*, client: RobotClient) -> str:
    """Give the client a new webhook secret; returns it (shown once by the caller)."""
    from crowdplatform.accounts.models import new_webhook_secret

    secret = new_webhook_secret()
    RobotClient.objects.filter(pk=client.pk).update(webhook_secret=secret)
    client.webhook_secret = secret
    return secret


def signup_allowed(*, address: str) -> bool:
    """Count a sign-up from ``address``; False once ``SIGNUP_LIMIT_PER_HOUR`` is reached.

    Counted in the shared cache (Redis in production) per client address and clock hour.
    If the cache is down, sign-up fails open: a new account is untrusted anyway (its game
    matches count only once it has passed honeypots), and people should not be turned
    away by an outage.
    """
    from django.conf import settings
    from django.core.cache import cache

    from crowdplatform.core.outages import CACHE_ERRORS

    key = f"signups:{hashlib.sha256(address.encode()).hexdigest()}:{int(time.time() // 3600)}"
    try:
        count = 1 if cache.add(key, 1, timeout=3600) else cache.incr(key)
    except CACHE_ERRORS:
        return True
    return count <= int(settings.SIGNUP_LIMIT_PER_HOUR)
