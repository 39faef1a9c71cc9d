"""Label statistics (Wilson, eta), the live c_m estimate, and what a game is served."""

from __future__ import annotations

import random
from datetime import timedelta
from decimal import Decimal

import pytest
from django.utils import timezone

from crowdplatform.labels import selectors
from crowdplatform.labels.matching_rate import PAPER_CM
from crowdplatform.labels.models import Label, Match, RateEstimate
from crowdplatform.labels.services import label_withdraw, rate_estimate_update
from crowdplatform.labels.tasks import matching_constant_estimate
from tests.labels.factories import (
    game_session,
    ground_truth,
    label_request,
    platform_group,
    player,
    record,
)
from tilegame.models import GameSession

pytestmark = pytest.mark.django_db


def test_eta_is_null_while_nobody_plays_and_follows_eq_1_when_they_do(robot, robot_api, group):
    label = label_request(robot[0], group)  # min 5 matches at 95 %
    url = f"/api/v1/label-requests/{label.pk}/"
    assert robot_api.get(url).json()["eta_seconds"] is None
    game_session(group)
    game_session(group)
    # p = 2 players, l = 1 open request, a_t = 3 without super-categories so a_g = 3 and
    # d = 1: rate = c_m * p * a_g / (d * l * a_t) = 0.0241 * 2; 5 matches needed.
    assert robot_api.get(url).json()["eta_seconds"] == pytest.approx(5 / (PAPER_CM * 2))
    # a second open request halves the rate per label
    label_request(robot[0], group)
    assert robot_api.get(url).json()["eta_seconds"] == pytest.approx(5 / (PAPER_CM * 2 / 2))


def test_eta_counts_only_recently_active_players(robot, robot_api, group):
    label = label_request(robot[0], group)
    stale = game_session(group)
    GameSession.objects.filter(pk=stale.pk).update(
        last_activity_at=timezone.now() - timedelta(minutes=30)
    )
    finished = game_session(group)
    finished.status = GameSession.Status.FINISHED
    finished.save(update_fields=["status"])
    assert robot_api.get(f"/api/v1/label-requests/{label.pk}/").json()["eta_seconds"] is None
    # a player who just recorded a match counts, even with the session finished
    record(label, "soft", finished)
    body = robot_api.get(f"/api/v1/label-requests/{label.pk}/").json()
    # 1 match of soft: 4 more needed at p = 1, l = 1
    assert body["eta_seconds"] == pytest.approx(4 / PAPER_CM)


def test_eta_uses_super_categories_and_the_live_estimate(robot, robot_api):
    group = platform_group(
        name="object-type",
        attributes=[("fork", "cutlery"), ("knife", "cutlery"), ("spoon", "cutlery")],
    )
    label = label_request(robot[0], group)
    game_session(group)
    RateEstimate.objects.create(c_m=0.05, se=0.001, windows=3, matches=30, exposure=600)
    from django.core.cache import cache

    cache.clear()
    # one super-category: E[s_g] = 1, so rate = c_m * p * E[s_g] / (l * a_t) = 0.05 / 3
    body = robot_api.get(f"/api/v1/label-requests/{label.pk}/").json()
    assert body["eta_seconds"] == pytest.approx(5 / (0.05 / 3))


def test_eta_of_accepted_withdrawn_and_hopeless_labels(robot, robot_api, group):
    game_session(group)
    accepted = label_request(robot[0], group, min_matches=1)
    record(accepted, "soft", game_session(group))
    withdrawn = label_withdraw(label=label_request(robot[0], group))
    hopeless = label_request(robot[0], group, accept_confidence=1)
    record(hopeless, "soft", game_session(group))
    record(hopeless, "hard", game_session(group))
    etas = {
        label.pk: robot_api.get(f"/api/v1/label-requests/{label.pk}/").json()["eta_seconds"]
        for label in (accepted, withdrawn, hopeless)
    }
    assert etas == {accepted.pk: 0.0, withdrawn.pk: None, hopeless.pk: None}


def test_c_m_is_the_paper_value_until_there_is_data():
    assert selectors.current_cm() == PAPER_CM
    assert rate_estimate_update() is None
    matching_constant_estimate.delay()  # the beat task: nothing to learn from yet
    assert RateEstimate.objects.count() == 0


def test_the_estimate_is_scheduled_on_beat():
    from crowdplatform.celery import app

    app.finalize()
    tasks = {entry["task"] for entry in app.conf.beat_schedule.values()}
    assert "labels.matching_constant_estimate" in tasks


def test_the_beat_task_recovers_a_known_c_m_from_live_data(robot, group):
    """4 players and 2 open requests for an hour; 24 matches per 5 minutes.

    a_t = 3 without super-categories, so eq. 1 says matches in the group per window =
    c_m * p * t = c_m * 4 * 300 -- 24 matches mean c_m = 0.02 s^-1.
    """
    now = timezone.now()
    long_ago = now - timedelta(hours=2)
    labels = [label_request(robot[0], group, min_matches=10_000) for _ in range(2)]
    Label.objects.filter(pk__in=[lb.pk for lb in labels]).update(created_at=long_ago)
    sessions = [game_session(group) for _ in range(4)]
    GameSession.objects.filter(pk__in=[s.pk for s in sessions]).update(
        created_at=long_ago, last_activity_at=now
    )
    soft = group.attributes.get(name="soft")
    rows = []
    for w in range(12):
        for i in range(24):
            rows.append(
                Match(
                    label=labels[i % 2],
                    attribute=soft,
                    player=sessions[i % 4].player,
                    session_ref=sessions[i % 4].pk,
                    dedupe_key=f"{w}-{i}",
                )
            )
    created = Match.objects.bulk_create(rows)
    start = now - timedelta(minutes=60)
    for w in range(12):
        ids = [m.pk for m in created[w * 24 : (w + 1) * 24]]
        Match.objects.filter(pk__in=ids).update(created_at=start + timedelta(minutes=5 * w + 2.5))
    estimate = rate_estimate_update(now=now)
    assert estimate is not None
    assert estimate.c_m == pytest.approx(0.02)
    assert (estimate.windows, estimate.matches) == (12, 288)
    assert selectors.current_cm() == pytest.approx(0.02)


def test_ground_truth_for_a_game(group):
    rng = random.Random(7)
    for name in ("soft", "medium", "hard"):
        for _ in range(6):
            ground_truth(group, name)
    soft, hard = group.attributes.get(name="soft"), group.attributes.get(name="hard")
    picked = selectors.ground_truth_for_game(group, [soft, hard], 5, rng=rng)
    assert set(picked) == {soft, hard}
    for attribute, labels in picked.items():
        assert len(labels) == 5 and len({lb.pk for lb in labels}) == 5
        assert all(lb.attribute_id == attribute.pk and lb.status == "ground_truth" for lb in labels)
    again = selectors.ground_truth_for_game(group, [soft, hard], 5, rng=random.Random(7))
    assert {a: [lb.pk for lb in v] for a, v in again.items()} == {
        a: [lb.pk for lb in v] for a, v in picked.items()
    }
    assert len(selectors.ground_truth_for_game(group, [soft], 50)[soft]) == 6
    assert [a.name for a in selectors.playable_attributes(group=group, min_per_attribute=6)] == [
        "hard",
        "medium",
        "soft",
    ]


def test_open_requests_for_a_game_prefer_fitting_hints_then_near_acceptance_then_age(robot, group):
    client = robot[0]
    soft, medium, hard = (group.attributes.get(name=n) for n in ("soft", "medium", "hard"))
    oldest = label_request(client, group)
    near = label_request(client, group, min_matches=5)
    for _ in range(3):
        record(near, "soft", game_session(group))
    hinted = label_request(client, group, hints=["soft"])
    disjoint = label_request(client, group, hints=["hard"])
    withdrawn = label_withdraw(label=label_request(client, group))
    accepted = label_request(client, group, min_matches=1, accept_confidence=Decimal("0.8"))
    assert record(accepted, "soft", game_session(group)).accepted
    picked = selectors.open_requests_for_game(group, [soft, medium], 10)
    assert picked == [hinted, near, oldest]
    assert disjoint not in picked and withdrawn not in picked and accepted not in picked
    assert selectors.open_requests_for_game(group, [soft, medium], 2) == [hinted, near]
    assert selectors.open_requests_for_game(group, [hard], 10)[0] == disjoint
    assert selectors.open_requests_for_game(group, [soft, medium], 10, exclude_ids=[hinted.pk]) == [
        near,
        oldest,
    ]


def test_active_players_count_matches_and_sessions_once(robot, group):
    label = label_request(robot[0], group)
    someone = player()
    session = game_session(group, someone)
    record(label, "soft", session)
    game_session(group, someone)  # the same person in a second session
    game_session(group)
    assert selectors.active_players(group=group) == 2
