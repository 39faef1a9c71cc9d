"""Requests join games at random, weighted by need; the ETA assumes the same draw."""

from __future__ import annotations

import random
from collections import Counter

import pytest

from crowdplatform.labels import selectors
from crowdplatform.labels.models import Label
from tests.labels.factories import game_session, label_request, record

pytestmark = pytest.mark.django_db


def test_players_do_not_all_see_the_same_top_requests(robot, group):
    labels = [label_request(robot[0], group, min_matches=5) for _ in range(8)]
    attributes = list(group.attributes.all())
    draws = [
        tuple(
            sorted(
                x.pk
                for x in selectors.open_requests_for_game(
                    group, attributes, 2, rng=random.Random(seed)
                )
            )
        )
        for seed in range(200)
    ]
    assert len(set(draws)) > 10  # not one fixed pair for everyone
    seen = Counter(pk for pair in draws for pk in pair)
    assert set(seen) == {label.pk for label in labels}  # nobody waits forever
    # without an rng (admin, tests) the order of preference is kept
    fixed = selectors.open_requests_for_game(group, attributes, 2)
    assert fixed == selectors.open_requests_for_game(group, attributes, 2)


def test_a_contested_request_is_drawn_less_but_still_drawn(robot, share_group):
    group = share_group  # the share rule keeps 2 of 4 open past min_matches
    contested = label_request(robot[0], group, min_matches=2)
    for attribute in ("soft", "hard", "soft", "hard"):
        record(contested, attribute, game_session(group))
    fresh = [label_request(robot[0], group, min_matches=5) for _ in range(3)]
    contested.refresh_from_db()
    assert contested.status == Label.Status.REQUEST and contested.matches >= contested.min_matches
    attributes = list(group.attributes.all())
    counts = Counter()
    for seed in range(400):
        for label in selectors.open_requests_for_game(
            group, attributes, 1, rng=random.Random(seed)
        ):
            counts[label.pk] += 1
    assert 0 < counts[contested.pk] < min(counts[f.pk] for f in fresh)


def test_the_eta_follows_the_draw_a_needier_request_is_predicted_sooner(robot, robot_api, group):
    from django.core.cache import cache

    game_session(group)
    needy = label_request(robot[0], group, min_matches=5)
    nearly = label_request(robot[0], group, min_matches=5)
    for _ in range(4):
        record(nearly, "soft", game_session(group))
    others = [label_request(robot[0], group, min_matches=5) for _ in range(4)]
    cache.clear()
    shares = {x.pk: selectors.draw_share(group, x) for x in [needy, nearly, *others]}
    assert sum(shares.values()) == pytest.approx(2.0)  # k = 2 requests per game
    assert shares[needy.pk] > shares[nearly.pk]
    eta = {
        x.pk: robot_api.get(f"/api/v1/label-requests/{x.pk}/").json()["eta_seconds"]
        for x in (needy, nearly)
    }
    # per match needed, the needy request is expected sooner (it is in more games)
    assert eta[needy.pk] / 5 < eta[nearly.pk] / 1
