"""Players who start sessions and submit moves at the same time, on the same label
requests, never deadlock, and every count ends where the recorded matches say
(PostgreSQL only: SQLite serialises writers)."""

from __future__ import annotations

import random
import threading

import pytest
from django.db import connection
from django.db.models import Count, Sum

from crowdplatform.labels.models import Label, LabelAttributeCount, Match
from tests.tilegame.game_factories import Player, playable_group, trained
from tilegame import engine
from tilegame.models import GameSession, HoneypotResult, MoveBatch, PlayerStats

PLAYERS = 4
SESSIONS_PER_PLAYER = 3
BATCHES_PER_SESSION = 4


def _play(player: Player, rng: random.Random, n: int) -> None:
    for _ in range(n):
        if player.state.phase == engine.CLEARED:
            player.do({"type": "next"})
        elif player.state.phase == engine.PLAYING:
            kind = "unknown" if rng.random() < 0.8 else None
            chain = player.chain_with(kind) or player.chains()[0]
            player.do({"type": "chain", "cells": chain})


def _deadlocks_counted() -> int:
    """Deadlocks PostgreSQL has detected in this database (``pg_stat_database``)."""
    import time

    time.sleep(0.5)  # exiting backends flush their statistics
    with connection.cursor() as cursor:
        cursor.execute("SELECT pg_stat_clear_snapshot()")
        cursor.execute("SELECT deadlocks FROM pg_stat_database WHERE datname = current_database()")
        return int(cursor.fetchone()[0])


@pytest.mark.django_db(transaction=True)
def test_session_creation_and_moves_run_concurrently_without_deadlock(robot, settings):
    if connection.vendor != "postgresql":
        pytest.skip("real concurrency needs PostgreSQL (SQLite serialises writers)")
    from rest_framework.test import APIClient

    from tests.factories import UserFactory

    settings.TILEGAME_IMAGES_PER_ATTRIBUTE = 2
    settings.TILEGAME_ACTION_BURST = 1000  # the bots play faster than people
    playable_group(robot[0], per_attribute=3, requests=2)
    users = [UserFactory(username=f"player{n}") for n in range(PLAYERS)]
    for user in users:
        trained(user, level=3)
    failures: list[object] = []
    barrier = threading.Barrier(PLAYERS)

    def run(n: int) -> None:
        from django.db import connection as thread_connection

        rng = random.Random(n)
        api = APIClient()
        api.force_login(users[n])
        try:
            barrier.wait()
            for _ in range(SESSIONS_PER_PLAYER):
                player = Player.start(api)  # replaces the player's previous session
                for _ in range(BATCHES_PER_SESSION):
                    start = len(player.actions)
                    _play(player, rng, rng.randint(2, 5))
                    if len(player.actions) == start:
                        break
                    response = player.submit(start=start)
                    if response.status_code != 200:
                        failures.append((n, response.status_code, response.content[:300]))
                        return
        except BaseException as exc:  # pragma: no cover - reported below
            failures.append(exc)
        finally:
            thread_connection.close()

    deadlocks_before = _deadlocks_counted()
    threads = [threading.Thread(target=run, args=(n,)) for n in range(PLAYERS)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not failures, failures
    # PostgreSQL's own count (the players' backends report it as they exit): 0 deadlocks
    assert _deadlocks_counted() == deadlocks_before

    assert Match.objects.exists()  # the bots did chain request tiles
    for label in Label.objects.filter(status=Label.Status.REQUEST):
        counted = LabelAttributeCount.objects.filter(label=label).aggregate(n=Sum("count"))["n"]
        assert label.matches == (counted or 0) == Match.objects.filter(label=label).count()
    per_player = dict(Match.objects.values_list("player").annotate(n=Count("pk")))
    for stats in PlayerStats.objects.filter(player__in=users):
        assert stats.matches == per_player.get(stats.player_id, 0)
        assert stats.games == SESSIONS_PER_PLAYER
        assert stats.honeypot_seen == HoneypotResult.objects.filter(player=stats.player).count()
    for session in GameSession.objects.all():
        batches = list(MoveBatch.objects.filter(session=session).values_list("start", "end"))
        assert [b[0] for b in batches] == [0] + [b[1] for b in batches[:-1]]  # contiguous
        assert (batches[-1][1] if batches else 0) == session.actions_verified
        assert session.labels_matched == Match.objects.filter(session_ref=session.pk).count()
    # each player's newest session is the only one left open
    assert GameSession.objects.filter(status=GameSession.Status.ACTIVE).count() <= PLAYERS
    assert not GameSession.objects.filter(
        status=GameSession.Status.ACTIVE, closed_reason=GameSession.Closed.REPLACED
    ).exists()
