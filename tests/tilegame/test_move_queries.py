"""A verified batch of moves costs at most 5 statements plus 2 per match it records
(label matches and honeypot results), in one transaction; through the API it costs that
plus what ``GET /api/v1/me/`` costs (authentication)."""

from __future__ import annotations

import random
from datetime import timedelta

import pytest
from django.db import connection
from django.test.utils import CaptureQueriesContext
from django.utils import timezone

from crowdplatform.labels.models import Label, Match
from tests.tilegame.game_factories import Player, trained
from tilegame import engine, services
from tilegame.models import GameSession, HoneypotResult

pytestmark = [pytest.mark.django_db, pytest.mark.usefixtures("small_boards")]

TRANSACTION_CONTROL = ("SAVEPOINT", "RELEASE SAVEPOINT", "ROLLBACK TO SAVEPOINT", "BEGIN", "COMMIT")


def _split(ctx) -> tuple[list[str], list[str]]:
    sql = [q["sql"] for q in ctx.captured_queries]
    control = [s for s in sql if s.startswith(TRANSACTION_CONTROL)]
    return [s for s in sql if s not in control], control


def _recorded() -> int:
    return Match.objects.count() + HoneypotResult.objects.count()


def _play(player: Player, n: int, rng: random.Random, *, unknown: float) -> int:
    """Play up to ``n`` actions, chaining unknown tiles with probability ``unknown``;
    return how many of them match an unknown or honeypot tile."""
    matches = 0
    for _ in range(n):
        if player.state.phase == engine.CLEARED:
            player.do({"type": "next"})
            continue
        if player.state.phase == engine.OVER:
            break
        kind = rng.choice(["unknown", "honeypot"]) if rng.random() < unknown else None
        chain = player.chain_with(kind) or player.chain_with(None) or player.chains()[0]
        result = player.do({"type": "chain", "cells": chain})
        matches += bool(result.get("match"))
    return matches


@pytest.mark.parametrize(("seed", "cap"), [(1, None), (2, 1), (3, 1)])
def test_statements_per_verified_batch_are_at_most_5_plus_2_per_recorded_match(
    worker_client, worker, group, django_assert_max_num_queries, settings, seed, cap
):
    # cap 1 (the default): a request met again in a later session is not recorded again
    settings.LABELS_MAX_MATCHES_PER_PLAYER = cap
    rng = random.Random(seed)
    trained(worker, level=3)
    # no label reaches acceptance here: accepting (once per label) also reads the label
    # for its webhook, and later matches of it are not recorded
    Label.objects.filter(status=Label.Status.REQUEST).update(min_matches=10_000)
    seen: dict[int, int] = {}
    for _ in range(4):  # sessions
        player = Player.start(worker_client)
        GameSession.objects.filter(pk=player.id).update(
            created_at=timezone.now() - timedelta(hours=1)
        )
        for _ in range(6):  # batches
            start = len(player.actions)
            claimed = _play(player, rng.randint(1, 6), rng, unknown=0.7)
            if len(player.actions) == start:
                break
            body = player.body(start=start)
            before = _recorded()
            with django_assert_max_num_queries(5 + 2 * claimed + 2) as ctx:
                outcome = services.game_moves_submit(
                    session_id=player.id, player=worker, now=timezone.now(), **body
                )
            k = _recorded() - before
            statements, control = _split(ctx)
            assert outcome.new_actions == len(body["actions"])
            assert k == claimed if cap is None else k <= claimed
            assert len(statements) <= 5 + 2 * k, statements
            assert len(control) == 2  # one transaction (here a savepoint in the test's)
            seen[k] = seen.get(k, 0) + 1
            if outcome.session.status != GameSession.Status.ACTIVE:
                break
    assert 0 in seen and any(k >= 1 for k in seen), seen  # both kinds were measured


def test_through_the_api_a_batch_adds_only_what_get_me_costs(worker_client, worker, group):
    from rest_framework.test import APIClient

    from tests.factories import UserFactory

    other = UserFactory(username="bob")
    other_client = APIClient()
    other_client.force_login(other)
    by_service, by_api = Player.start(other_client), Player.start(worker_client)
    with CaptureQueriesContext(connection) as me:
        assert worker_client.get("/api/v1/me/").status_code == 200
    for player in (by_service, by_api):
        player.play_known(3)
    with CaptureQueriesContext(connection) as service:
        services.game_moves_submit(session_id=by_service.id, player=other, **by_service.body())
    with CaptureQueriesContext(connection) as api:
        response = by_api.submit()
    assert response.status_code == 200 and response.json()["accepted"] == 3
    # the API adds the session and user look-ups, no more than GET /me/ makes
    assert (
        len(_split(service)[0])
        < len(_split(api)[0])
        <= len(_split(service)[0]) + len(_split(me)[0])
    )


def test_the_moves_answer_is_what_its_serializer_describes(worker_client, worker, group):
    from tilegame.api import _moves_result
    from tilegame.serializers import MovesResultSerializer

    trained(worker, level=3)
    player = Player.start(worker_client)
    while player.state.phase == engine.PLAYING:  # up to a cleared level: every field set
        player.play_known(1)
    outcome = services.game_moves_submit(session_id=player.id, player=worker, **player.body())
    answer = _moves_result(outcome)
    assert answer == MovesResultSerializer(answer).data
    assert set(answer) == set(MovesResultSerializer().fields)
    assert answer["xp_gained"] > 0 and "level_cleared" in answer["events"]
