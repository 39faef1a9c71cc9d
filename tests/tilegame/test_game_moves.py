"""Proof of Play: the server accepts only moves it replays, records their matches once, and
counts every refusal against the session."""

from __future__ import annotations

import threading
from datetime import timedelta

import pytest
from django.db import connection
from django.utils import timezone

from crowdplatform.labels.models import Label, Match
from tests.tilegame.game_factories import Player, playable_group, trained
from tilegame import engine
from tilegame.models import (
    GameSession,
    HoneypotResult,
    MoveBatch,
    PlayerStats,
    RefusedSubmission,
    SessionTile,
)

pytestmark = [pytest.mark.django_db, pytest.mark.usefixtures("small_boards")]


@pytest.fixture
def player(worker_client, group):
    return Player.start(worker_client)


def _snapshot(session_id: int) -> tuple:
    play = GameSession.objects.get(pk=session_id)
    return (
        play.actions_verified,
        play.digest,
        play.total,
        MoveBatch.objects.filter(session_id=session_id).count(),
        Match.objects.count(),
        HoneypotResult.objects.count(),
        PlayerStats.objects.get(player=GameSession.objects.get(pk=session_id).player).xp,
    )


def _refusals(session_id: int) -> int:
    return GameSession.objects.get(pk=session_id).refusals


def _trained_player(worker_client, worker) -> Player:
    trained(worker, level=3)
    return Player.start(worker_client)


def _with_unknown(worker_client, worker, kind: str) -> Player:
    """A level-3 session whose board offers a clearing chain through a ``kind`` tile."""
    for _ in range(30):
        player = _trained_player(worker_client, worker)
        for _ in range(12):
            chain = player.chain_with(kind)
            if chain is not None:
                player.do({"type": "chain", "cells": chain})
                return player
            if player.state.phase != engine.PLAYING:
                break
            player.do({"type": "chain", "cells": player.chain_with(None) or player.chains()[0]})
    raise AssertionError(f"no chain through a {kind} tile in 30 sessions")


def test_verified_moves_update_score_errors_and_xp(player, worker):
    player.play_known(3)
    player.do({"type": "chain", "cells": player.error_chain()})
    response = player.submit()
    assert response.status_code == 200, response.content
    data = response.json()
    assert data["accepted"] == 4 and data["duplicate"] is False
    assert data["actions_verified"] == 4
    assert data["score"] == player.state.score > 0
    assert data["errors"] == 1
    assert data["digest"] == engine.digest(player.state)
    points = sum(r["points"] for r in player.results if r["kind"] == "clear")
    assert data["xp_gained"] == points == data["player_xp"]
    play = GameSession.objects.get(pk=player.id)
    assert play.state_json == engine.state_to_json(player.state)
    assert PlayerStats.objects.get(player=worker).total_score == player.state.total


def test_resending_a_verified_prefix_is_harmless(player):
    player.play_known(3)
    assert player.submit().json()["accepted"] == 3
    before = _snapshot(player.id)
    again = player.submit()
    assert again.status_code == 200 and again.json()["duplicate"] is True
    assert again.json()["accepted"] == 0
    assert player.submit(start=1).json()["duplicate"] is True
    assert _snapshot(player.id) == before
    # a longer proof that starts with the verified actions: only the tail is new
    player.play_known(2)
    data = player.submit(start=0).json()
    assert data["accepted"] == 2 and data["actions_verified"] == 5
    assert data["digest"] == engine.digest(player.state)
    assert list(MoveBatch.objects.filter(session_id=player.id).values_list("start", "end")) == [
        (0, 3),
        (3, 5),
    ]
    assert _refusals(player.id) == 0


def test_a_match_on_a_request_tile_is_recorded_once(worker_client, worker, group):
    player = _with_unknown(worker_client, worker, "unknown")
    match = player.results[-1]["match"]
    tile = SessionTile.objects.get(session_id=player.id, index=match["tile"])
    response = player.submit()
    assert response.status_code == 200, response.content
    recorded = Match.objects.get()
    assert recorded.label_id == tile.label_id and recorded.player == worker
    assert recorded.attribute.name == player.names[match["attribute"]]
    label = Label.objects.get(pk=tile.label_id)
    assert label.matches == 1 and label.attribute.name == player.names[match["attribute"]]
    assert player.submit().json()["duplicate"] is True
    assert Match.objects.count() == 1
    assert PlayerStats.objects.get(player=worker).matches == 1
    assert not HoneypotResult.objects.exists()


def test_a_honeypot_match_measures_reliability_and_is_no_label_match(worker_client, worker, group):
    player = _with_unknown(worker_client, worker, "honeypot")
    match = player.results[-1]["match"]
    tile = SessionTile.objects.get(session_id=player.id, index=match["tile"])
    assert player.submit().status_code == 200
    result = HoneypotResult.objects.get()
    claimed = player.names[match["attribute"]]
    assert result.attribute.name == claimed and result.label_id == tile.label_id
    assert result.correct == (claimed == tile.attribute.name)
    assert not Match.objects.filter(label_id=tile.label_id).exists()
    stats = PlayerStats.objects.get(player=worker)
    assert stats.honeypot_seen == 1 and stats.honeypot_correct == int(result.correct)
    assert stats.reliability == pytest.approx((int(result.correct) + 1) / 3)
    player.submit()
    assert HoneypotResult.objects.count() == 1


def _assert_refused(player, response, status: int, code: str, before: tuple, refusals: int):
    assert response.status_code == status, response.content
    body = response.json()
    assert body["code"] == code and body["detail"]
    assert set(body) == {"detail", "code", "index", "refusals", "status"}
    assert _snapshot(player.id) == before  # nothing recorded
    assert _refusals(player.id) == refusals == body["refusals"]
    assert RefusedSubmission.objects.filter(session_id=player.id, code=code).exists()
    return body


def test_a_wrong_seed_is_refused(player):
    player.play_known(2)
    before = _snapshot(player.id)
    response = player.submit(seed=(player.seed + 1) % 2**32)
    _assert_refused(player, response, 422, "wrong_seed", before, 1)


def test_an_impossible_chain_is_refused_with_its_index(player):
    player.play_known(2)
    player.actions.append({"type": "chain", "cells": [[0, 0], [2, 0], [3, 0]]})
    before = _snapshot(player.id)
    body = player.body(end=2)
    body["actions"] = player.actions
    response = player.api.post(f"/api/v1/game/sessions/{player.id}/moves/", body, format="json")
    refusal = _assert_refused(player, response, 422, "not_adjacent", before, 1)
    assert refusal["index"] == 2


def _swapped_digest(player, actions) -> str | None:
    """The digest after ``actions``, or None if they do not replay at all."""
    try:
        state, _ = engine.replay(player.seed, player.codes, actions, player.payload["start_level"])
    except engine.ReplayError:
        return None
    return engine.digest(state)


def test_a_tampered_order_is_refused(player, worker):
    player.play_known(4)
    honest = player.body()
    # Two chains in separate columns may commute (same tiles refilled either way): such a
    # swap is itself legal and rightly accepted. Tamper with a pair whose order matters.
    for i in range(len(honest["actions"]) - 1):
        actions = list(honest["actions"])
        actions[i], actions[i + 1] = actions[i + 1], actions[i]
        if _swapped_digest(player, actions) != honest["digest"]:
            break
    else:
        pytest.skip("every swap of this deal replays to the same state")
    before = _snapshot(player.id)
    response = player.api.post(
        f"/api/v1/game/sessions/{player.id}/moves/", {**honest, "actions": actions}, format="json"
    )
    assert response.status_code == 422
    # either the swapped chain is no longer legal there, or the digest gives it away
    assert (
        response.json()["code"]
        in {"digest_mismatch"}
        | {
            "not_adjacent",
            "out_of_bounds",
            "repeated_cell",
            "too_short",
        }
        or response.json()["index"] is not None
    )
    assert _snapshot(player.id) == before and _refusals(player.id) == 1
    wrong_digest = player.submit(digest="0" * 64)
    _assert_refused(player, wrong_digest, 422, "digest_mismatch", before, 2)


def test_rewriting_verified_history_is_refused(player):
    player.play_known(3)
    assert player.submit().status_code == 200
    before = _snapshot(player.id)
    body = player.body()
    first = body["actions"][0]
    reversed_first = {"type": "chain", "cells": first["cells"][::-1]}  # as legal, but not it
    body["actions"] = [reversed_first] + body["actions"][1:]
    response = player.api.post(f"/api/v1/game/sessions/{player.id}/moves/", body, format="json")
    _assert_refused(player, response, 422, "history_mismatch", before, 1)


def test_too_many_actions_for_the_time_elapsed_are_refused(player, settings):
    settings.TILEGAME_ACTION_BURST = 3
    settings.TILEGAME_ACTIONS_PER_SECOND = 1
    player.play_known(5)
    before = _snapshot(player.id)
    _assert_refused(player, player.submit(), 429, "too_fast", before, 1)
    GameSession.objects.filter(pk=player.id).update(
        action_budget=0, action_budget_at=timezone.now() - timedelta(seconds=10)
    )
    assert player.submit().status_code == 429  # the bucket holds 3, however long it waited
    player.actions = player.actions[:3]
    assert player.submit().status_code == 200  # three fit


def test_a_lost_level_ends_the_session_and_later_moves_are_refused(player, worker):
    limit = engine.level_info(1)["error_limit"]
    for _ in range(limit + 1):
        player.do({"type": "chain", "cells": player.error_chain()})
    assert player.results[-1]["events"] == ["level_lost"]
    data = player.submit().json()
    assert data["phase"] == engine.OVER and data["status"] == "finished"
    session = GameSession.objects.get(pk=player.id)
    assert session.status == GameSession.Status.FINISHED
    assert session.closed_reason == "game_over"
    before = _snapshot(player.id)
    player.actions.append({"type": "next"})
    response = player.api.post(
        f"/api/v1/game/sessions/{player.id}/moves/",
        {**player.body(end=limit + 1), "actions": player.actions},
        format="json",
    )
    _assert_refused(player, response, 409, "session_finished", before, 1)


def test_a_cleared_level_is_decided_by_the_replay_and_raises_the_player_level(player, worker):
    target = engine.level_info(1)["target"]
    while player.state.phase == engine.PLAYING:
        player.play_known(1)
    assert player.state.score >= target
    data = player.submit().json()
    assert data["phase"] == engine.CLEARED and "level_cleared" in data["events"]
    stats = PlayerStats.objects.get(player=worker)
    assert stats.level == 2
    points = sum(r["points"] for r in player.results if r["kind"] == "clear")
    assert stats.xp == points + 100 == data["xp"]
    player.do({"type": "next"})
    data = player.submit().json()
    assert data["level"] == 2 and data["phase"] == engine.PLAYING
    assert data["level_info"]["target"] == engine.level_info(2)["target"]


def test_a_claimed_level_end_without_the_moves_is_refused(player):
    player.play_known(1)
    player.actions.append({"type": "next"})  # "I cleared the level"
    before = _snapshot(player.id)
    body = {**player.body(end=1), "actions": player.actions}
    response = player.api.post(f"/api/v1/game/sessions/{player.id}/moves/", body, format="json")
    refusal = _assert_refused(player, response, 422, "not_cleared", before, 1)
    assert refusal["index"] == 1


def test_a_gap_is_out_of_sync_and_not_counted(player):
    player.play_known(3)
    before = _snapshot(player.id)
    response = player.submit(start=1)
    assert response.status_code == 409 and response.json()["code"] == "out_of_sync"
    assert _snapshot(player.id) == before and _refusals(player.id) == 0


def test_too_many_refusals_close_the_session(player, settings):
    settings.TILEGAME_MAX_REFUSALS = 2
    player.play_known(1)
    assert player.submit(digest="1" * 64).json()["status"] == "active"
    second = player.submit(digest="2" * 64).json()
    assert second["refusals"] == 2 and second["status"] == "abandoned"
    session = GameSession.objects.get(pk=player.id)
    assert session.status == GameSession.Status.ABANDONED
    assert session.closed_reason == "refusals"
    assert player.submit().json()["code"] == "session_finished"


def test_malformed_bodies_are_400_naming_the_field_and_count_nothing(player):
    url = f"/api/v1/game/sessions/{player.id}/moves/"
    good = player.body()
    for field, value in [
        ("seed", -1),
        ("seed", "x"),
        ("start", -1),
        ("start", 2**70),  # was a 500: too large to store with the refusal
        ("actions", "chain"),
        ("actions", [1, 2]),
        ("digest", "abc"),
    ]:
        response = player.api.post(url, {**good, field: value}, format="json")
        assert response.status_code == 400 and field in response.json(), (field, value)
    response = player.api.post(url, {"seed": player.seed}, format="json")
    assert response.status_code == 400
    assert {"start", "actions", "digest"} <= set(response.json())
    assert _refusals(player.id) == 0 and not RefusedSubmission.objects.exists()
    assert (
        player.api.post("/api/v1/game/sessions/999999/moves/", good, format="json").status_code
        == 404
    )


@pytest.mark.django_db(transaction=True)
def test_concurrent_resubmissions_record_the_match_exactly_once(
    django_db_blocker, settings, tmp_path, robot
):
    if connection.vendor != "postgresql":
        pytest.skip("real concurrency needs PostgreSQL (SQLite serialises writers)")
    from rest_framework.test import APIClient

    from tests.factories import UserFactory

    playable_group(robot[0], per_attribute=3, requests=2)
    user = UserFactory(username="racer")
    api = APIClient()
    api.force_login(user)
    player = _with_unknown(api, user, "unknown")
    body = player.body()
    statuses: list[int] = []
    accepted: list[int] = []
    barrier = threading.Barrier(6)

    def send() -> None:
        client = APIClient()
        client.force_login(user)
        barrier.wait()
        try:
            response = client.post(f"/api/v1/game/sessions/{player.id}/moves/", body, format="json")
            statuses.append(response.status_code)
            accepted.append(response.json().get("accepted", -1))
        finally:
            connection.close()

    threads = [threading.Thread(target=send) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert statuses == [200] * 6
    assert sorted(accepted) == [0] * 5 + [len(body["actions"])]
    assert Match.objects.filter(session_ref=player.id).count() == 1
    assert MoveBatch.objects.filter(session_id=player.id).count() == 1
    label = Label.objects.get(pk=Match.objects.get().label_id)
    assert label.matches == 1
    assert GameSession.objects.get(pk=player.id).refusals == 0
