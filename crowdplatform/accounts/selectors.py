"""Reads with rules for accounts."""

from __future__ import annotations

from crowdplatform.accounts.models import RobotClient, RobotToken, WorkerSkill, hash_token
from crowdplatform.accounts.services import REQUESTERS_GROUP


def token_lookup(*, raw: str) -> RobotToken | None:
    """The active token whose digest matches, with its client, or None."""
    return (
        RobotToken.objects.select_related("client", "client__owner")
        .filter(key_hash=hash_token(raw), revoked_at__isnull=True, client__is_active=True)
        .first()
    )


def user_is_requester(user) -> bool:
    if not getattr(user, "is_authenticated", False):
        return False
    return user.is_superuser or (
        user.is_staff and user.groups.filter(name=REQUESTERS_GROUP).exists()
    )


def robot_client_of(request) -> RobotClient | None:
    """The robot client making this API request, if it authenticated with a token."""
    auth = getattr(request, "auth", None)
    return auth.client if isinstance(auth, RobotToken) else None


def skill_section(user) -> dict | None:
    """The profile section of a worker's own skill, or None before their first answer.

    Shown: the one reliability, the answers behind it (game and HIT gold together, one
    counter: nothing that tells a honeypot from a request), whether the worker's game
    matches count yet, and when it was last refreshed.
    """
    from django.conf import settings

    skill = WorkerSkill.objects.filter(user=user).first()
    if skill is None:
        return None
    need = int(settings.LABELS_PROBATION_HONEYPOTS)
    rate = (skill.honeypots_correct + 1) / (skill.honeypots_seen + 2)
    counting = need <= 0 or (
        skill.honeypots_seen >= need and rate >= float(settings.LABELS_PROBATION_RELIABILITY)
    )
    return {
        "title": "Your skill",
        "template": "accounts/skill_section.html",
        "context": {
            "reliability": skill.reliability,
            "answers": max(skill.game_answers, skill.honeypots_seen) + skill.gold_seen,
            "counting": counting,
            "refreshed_at": skill.refreshed_at,
        },
    }
