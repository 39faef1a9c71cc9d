"""The game as a source of player activity for the label system (see labels.activity)."""

from __future__ import annotations

from collections.abc import Iterable
from datetime import datetime

from tilegame.models import GameSession


class GameActivity:
    """A player is active in a group while a session of theirs is open and touched."""

    def player_ids(
        self, *, group_id: int, since: datetime, until: datetime | None
    ) -> Iterable[int]:
        sessions = GameSession.objects.filter(
            attribute_group_id=group_id, last_activity_at__gte=since
        )
        if until is None:
            sessions = sessions.filter(status=GameSession.Status.ACTIVE)
        else:
            sessions = sessions.filter(created_at__lt=until)
        return sessions.values_list("player_id", flat=True).distinct()

    def group_ids(self, *, since: datetime) -> Iterable[int]:
        return (
            GameSession.objects.filter(last_activity_at__gte=since)
            .values_list("attribute_group_id", flat=True)
            .distinct()
        )
