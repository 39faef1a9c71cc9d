"""Reads with rules for accounts."""

from __future__ import annotations

from crowdplatform.accounts.models import RobotClient, RobotToken, hash_token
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
