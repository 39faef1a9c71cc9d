"""Writes for accounts: sign-up, robot clients, tokens, the requesters group, worker skill."""

from __future__ import annotations

import hashlib
import secrets
import time
from datetime import timedelta

from django.contrib.auth import get_user_model
from django.contrib.auth.models import Group, Permission
from django.db import transaction
from django.utils import timezone

from crowdplatform.accounts.models import (
    RobotClient,
    RobotToken,
    WorkerProfile,
    WorkerSkill,
    hash_token,
)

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


#: Game answers a Dawid–Skene accuracy needs before it replaces the honeypot counts.
SKILL_MIN_GAME_ANSWERS = 5


def skill_reliability(
    *,
    honeypots_seen: int,
    honeypots_correct: int,
    gold_seen: int,
    gold_correct: int,
    game_answers: int = 0,
    game_accuracy: float | None = None,
) -> float:
    """One reliability from every kind of answer: a Beta(1, 1) posterior mean.

    The game contributes its Dawid–Skene accuracy as ``game_answers`` soft answers
    (honeypots are among them, clamped to their truth in the fit) once there are
    ``SKILL_MIN_GAME_ANSWERS``; before, its honeypot counts. HIT gold adds its counts.
    """
    if game_accuracy is not None and game_answers >= SKILL_MIN_GAME_ANSWERS:
        right, seen = float(game_accuracy) * game_answers, float(game_answers)
    else:
        right, seen = float(honeypots_correct), float(honeypots_seen)
    value = (right + gold_correct + 1.0) / (seen + gold_seen + 2.0)
    return min(max(value, 0.0), 1.0)


def worker_skill_update(*, user_id: int, **fields) -> WorkerSkill:
    """Store part of a worker's skill (the game's or the HITs' fields) and recompute
    the one reliability from all of them."""
    from django.utils import timezone

    with transaction.atomic():
        skill, _ = WorkerSkill.objects.select_for_update().get_or_create(user_id=user_id)
        for name, value in fields.items():
            setattr(skill, name, value)
        skill.reliability = skill_reliability(
            honeypots_seen=skill.honeypots_seen,
            honeypots_correct=skill.honeypots_correct,
            gold_seen=skill.gold_seen,
            gold_correct=skill.gold_correct,
            game_answers=skill.game_answers,
            game_accuracy=skill.game_accuracy,
        )
        skill.refreshed_at = timezone.now()
        skill.save()
    return skill
