"""The move budget is a token bucket with a cap (idle time is not banked), and actions are
stored as the engine reads them (``3.0`` is ``3``), so resubmissions replay."""

from __future__ import annotations

from datetime import timedelta

import pytest
from django.utils import timezone

from tests.tilegame.game_factories import Player
from tilegame import conf, engine, selectors, services
from tilegame.models import GameSession, MoveBatch, RefusedSubmission

pytestmark = [pytest.mark.django_db, pytest.mark.usefixtures("small_boards")]


@pytest.fixture
def player(worker_client, group):
    return Player.start(worker_client)


def _play(player: Player, n: int) -> None:
    """``n`` legal actions: known-tile chains, ``next`` after a cleared level."""
    for _ in range(n):
        if player.state.phase == engine.CLEARED:
            player.do({"type": "next"})
        else:
            player.do({"type": "chain", "cells": player.chain_with(None) or player.chains()[0]})


def _age(player: Player, seconds: float) -> None:
    """As if the session (and its bucket) had been idle for ``seconds``."""
    past = timezone.now() - timedelta(seconds=seconds)
    GameSession.objects.filter(pk=player.id).update(created_at=past, action_budget_at=past)


def test_idle_time_is_not_banked_211_actions_after_60_s_are_refused(player):
    """The issue's measurement: the old rule (40 + 3 x 60 = 220) took 211 at once."""
    assert conf.action_burst() == 40 and conf.actions_per_second() == 3
    _play(player, 211)
    _age(player, 60)
    response = player.submit()
    assert response.status_code == 429 and response.json()["code"] == "too_fast"
    assert GameSession.objects.get(pk=player.id).actions_verified == 0
    assert not MoveBatch.objects.exists()


def test_the_bucket_refills_at_the_rate_up_to_the_burst(player, settings):
    settings.TILEGAME_ACTION_BURST = 10
    settings.TILEGAME_ACTIONS_PER_SECOND = 2
    _play(player, 30)
    assert player.submit(end=10).status_code == 200  # a new session's bucket is full
    session = GameSession.objects.get(pk=player.id)
    assert session.action_budget == 0 and session.action_budget_at is not None
    shown = player.api.get(f"/api/v1/game/sessions/{player.id}/").json()["move_budget"]
    assert shown["burst"] == 10 and shown["per_second"] == 2 and shown["available"] <= 1
    assert selectors.action_budget(session, session.action_budget_at) == 0
    now = session.action_budget_at + timedelta(seconds=2)  # 4 tokens back
    body = player.body(start=10, end=15)
    with pytest.raises(services.MoveTooFast):
        services.game_moves_submit(session_id=player.id, player=session.player, now=now, **body)
    body = player.body(start=10, end=14)
    outcome = services.game_moves_submit(
        session_id=player.id, player=session.player, now=now, **body
    )
    assert outcome.new_actions == 4
    later = now + timedelta(hours=1)  # an hour idle refills the burst, not 7200 actions
    body = player.body(start=14, end=25)
    with pytest.raises(services.MoveTooFast):
        services.game_moves_submit(session_id=player.id, player=session.player, now=later, **body)
    body = player.body(start=14, end=24)
    outcome = services.game_moves_submit(
        session_id=player.id, player=session.player, now=later, **body
    )
    assert outcome.new_actions == 10
    assert GameSession.objects.get(pk=player.id).action_budget == pytest.approx(0)


def test_a_refused_or_repeated_batch_spends_nothing(player, settings):
    settings.TILEGAME_ACTION_BURST = 5
    _play(player, 8)
    assert player.submit(end=8).status_code == 429
    assert GameSession.objects.get(pk=player.id).action_budget_at is None  # still full
    assert player.submit(end=3).status_code == 200
    spent = GameSession.objects.get(pk=player.id).action_budget
    assert player.submit(end=3).json()["duplicate"] is True
    assert GameSession.objects.get(pk=player.id).action_budget == spent


def test_integral_floats_are_stored_as_integers_and_resubmissions_replay(player):
    _play(player, 3)
    as_floats = [
        {"type": "chain", "cells": [[float(c), float(r)] for c, r in a["cells"]]}
        for a in player.actions
    ]
    response = player.submit(actions=as_floats)
    assert response.status_code == 200, response.content
    stored = MoveBatch.objects.get(session_id=player.id).actions
    assert stored == player.actions
    assert all(type(v) is int for a in stored for cell in a["cells"] for v in cell)
    _play(player, 1)
    again = player.submit()  # the same history sent with integers, plus one new action
    assert again.status_code == 200, again.content
    assert again.json()["accepted"] == 1


@pytest.mark.parametrize("bad", [2.5, -0.5, 2.0**60])
def test_a_number_that_is_not_an_integer_is_a_400_naming_the_actions(player, bad):
    _play(player, 2)
    actions = [dict(a) for a in player.actions]
    actions[1] = {"type": "chain", "cells": [[bad, 0], *actions[1]["cells"][1:]]}
    url = f"/api/v1/game/sessions/{player.id}/moves/"
    response = player.api.post(url, {**player.body(), "actions": actions}, format="json")
    assert response.status_code == 400, response.content
    assert "actions" in response.json() and "Action 1" in str(response.json()["actions"])
    assert not RefusedSubmission.objects.exists()
    assert GameSession.objects.get(pk=player.id).actions_verified == 0


def test_an_unknown_field_in_a_move_batch_is_a_400_naming_it(player):
    _play(player, 1)
    url = f"/api/v1/game/sessions/{player.id}/moves/"
    response = player.api.post(url, {**player.body(), "digets": "0" * 64}, format="json")
    assert response.status_code == 400 and "digets" in response.json()
    assert GameSession.objects.get(pk=player.id).actions_verified == 0


def test_the_service_normalises_actions_too(player):
    _play(player, 2)
    body = player.body()
    body["actions"] = [
        {"type": "chain", "cells": [[float(c), r] for c, r in a["cells"]]} for a in body["actions"]
    ]
    session = GameSession.objects.get(pk=player.id)
    services.game_moves_submit(session_id=player.id, player=session.player, **body)
    assert MoveBatch.objects.get(session_id=player.id).actions == player.actions
