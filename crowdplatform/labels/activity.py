"""Who is answering a group right now: sources of player activity other than matches.

The matching-rate model (seed 001 eq. 1) needs the number of players active in a group.
Matches are the label system's own evidence; a game session that is open and touched
is another, but sessions belong to the game, which depends on the labels and not the
other way round. So the game registers a source here (``tilegame.apps``), and the label
system asks every registered source without importing it.
"""

from __future__ import annotations

from collections.abc import Iterable
from datetime import datetime
from typing import Protocol


class ActivitySource(Protocol):
    def player_ids(
        self, *, group_id: int, since: datetime, until: datetime | None
    ) -> Iterable[int]: ...

    def group_ids(self, *, since: datetime) -> Iterable[int]: ...


_sources: dict[str, ActivitySource] = {}


def register(name: str, source: ActivitySource) -> None:
    """Add (or replace) a named source; called from an app's ``ready()``."""
    _sources[name] = source


def player_ids(*, group_id: int, since: datetime, until: datetime | None = None) -> set[int]:
    """Players active in the group in ``[since, until)`` (``until=None``: active now)."""
    out: set[int] = set()
    for source in _sources.values():
        out.update(source.player_ids(group_id=group_id, since=since, until=until))
    return out


def group_ids(*, since: datetime) -> set[int]:
    """Groups with any activity since ``since``."""
    out: set[int] = set()
    for source in _sources.values():
        out.update(source.group_ids(since=since))
    return out
