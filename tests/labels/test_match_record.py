"""match_record: matches aggregate into labels exactly, once, and accept at the threshold."""

from __future__ import annotations

import threading
from decimal import Decimal

import pytest
from django.core.exceptions import ValidationError
from django.db import connection

from crowdplatform.labels.models import Label, LabelAttributeCount, Match
from crowdplatform.labels.services import match_record
from tests.labels.factories import (
    game_session,
    ground_truth,
    label_request,
    platform_group,
    player,
    record,
)


@pytest.mark.django_db
def test_most_common_match_wins_with_its_share_as_confidence(robot, share_group):
    group = share_group  # seed 001's plain rule
    label = label_request(robot[0], group, min_matches=100)
    for attribute in ["hard", "soft", "soft", "medium", "soft"]:
        outcome = record(label, attribute, game_session(group))
        assert outcome.recorded and outcome.reason == "recorded"
    label.refresh_from_db()
    assert label.attribute.name == "soft"
    assert label.confidence == pytest.approx(3 / 5)
    assert label.matches == 5
    assert dict(label.attribute_counts.values_list("attribute__name", "count")) == {
        "soft": 3,
        "hard": 1,
        "medium": 1,
    }


@pytest.mark.django_db
def test_resubmitting_the_same_match_changes_nothing(robot, group, settings):
    settings.LABELS_MAX_MATCHES_PER_PLAYER = None  # another chain of one session counts too
    label = label_request(robot[0], group)
    session = game_session(group)
    first = record(label, "soft", session, key="action-7")
    again = record(label, "soft", session, key="action-7")
    assert first.recorded and not again.recorded and again.reason == "duplicate"
    assert again.match.pk == first.match.pk
    label.refresh_from_db()
    assert label.matches == 1 and Match.objects.count() == 1
    # the same chain in another session, or another chain in this one, does count
    assert record(label, "soft", game_session(group), key="action-7").recorded
    assert record(label, "soft", session, key="action-9").recorded
    label.refresh_from_db()
    assert label.matches == 3


@pytest.mark.django_db
@pytest.mark.parametrize(
    ("min_matches", "accept", "votes", "accepted"),
    [
        (20, "0.95", ["soft"] * 19 + ["hard"], True),  # exactly 95 %
        (20, "0.95", ["soft"] * 18 + ["hard"] * 2, False),  # 90 %
        (21, "0.95", ["soft"] * 19 + ["hard"], False),  # one match short
        (10, "0.9", ["soft"] * 9 + ["hard"], True),  # exactly 90 %, exactly 10 matches
        (5, "1", ["soft"] * 5, True),
        (4, "0.5", ["soft", "soft", "hard", "hard"], False),  # a tie is never accepted
    ],
)
def test_acceptance_is_exact_at_the_threshold(
    robot, share_group, min_matches, accept, votes, accepted
):
    """The share rule (seed 001's), kept per group, accepts exactly as before."""
    group = share_group
    label = label_request(
        robot[0], group, min_matches=min_matches, accept_confidence=Decimal(accept)
    )
    outcomes = [record(label, v, game_session(group)) for v in sorted(votes, reverse=True)]
    label.refresh_from_db()
    assert (label.status == Label.Status.ACCEPTED) is accepted
    assert (label.accepted_at is not None) is accepted
    if accepted:
        assert outcomes[-1].accepted and not any(o.accepted for o in outcomes[:-1])
        assert label.attribute.name == "soft"


@pytest.mark.django_db
def test_an_accepted_label_counts_no_more_matches_and_is_known_to_games_once_confirmed(
    robot, group
):
    from crowdplatform.labels.selectors import (
        ground_truth_for_game,
        open_requests_for_game,
        playable_attributes,
    )
    from crowdplatform.labels.services import label_confirm

    label = label_request(robot[0], group, min_matches=2)
    record(label, "hard", game_session(group))
    assert record(label, "hard", game_session(group)).accepted
    late = record(label, "soft", game_session(group))
    assert not late.recorded and late.reason == "closed"
    label.refresh_from_db()
    assert label.matches == 2 and label.confidence > 0.95
    hard = group.attributes.get(name="hard")
    # accepted, not confirmed: never a known tile (nor a honeypot), the group not playable
    assert ground_truth_for_game(group, [hard], 5)[hard] == []
    assert playable_attributes(group=group) == []
    assert open_requests_for_game(group, list(group.attributes.all()), 5) == []
    label_confirm(label=label)
    assert ground_truth_for_game(group, [hard], 5)[hard] == [label]
    assert playable_attributes(group=group) == [hard]


@pytest.mark.django_db
def test_matches_outside_the_hints_are_not_counted(robot, group):
    label = label_request(robot[0], group, hints=["soft", "medium"])
    outcome = record(label, "hard", game_session(group))
    assert not outcome.recorded and outcome.reason == "not_permitted"
    assert record(label, "medium", game_session(group)).recorded
    label.refresh_from_db()
    assert label.matches == 1


@pytest.mark.django_db
def test_a_per_player_cap_can_be_configured(robot, group, settings):
    settings.LABELS_MAX_MATCHES_PER_PLAYER = 2
    label = label_request(robot[0], group)
    session = game_session(group)
    assert record(label, "soft", session).recorded
    assert record(label, "soft", session).recorded
    assert record(label, "soft", session).reason == "capped"
    label.refresh_from_db()
    assert label.matches == 2


@pytest.mark.django_db
def test_matches_that_do_not_fit_the_label_are_refused(robot, group):
    other = platform_group(name="object-type", attributes=["fork", "knife"])
    label = label_request(robot[0], group)
    session = game_session(group)
    fork = other.attributes.get(name="fork")
    soft = group.attributes.get(name="soft")
    with pytest.raises(ValidationError) as err:
        match_record(
            label=label, attribute=fork, player=session.player, game_session=session, dedupe_key="1"
        )
    assert "attribute" in err.value.message_dict
    with pytest.raises(ValidationError) as err:
        match_record(
            label=label, attribute=soft, player=player(), game_session=session, dedupe_key="1"
        )
    assert "player" in err.value.message_dict
    foreign = game_session(other)
    with pytest.raises(ValidationError) as err:
        match_record(
            label=label, attribute=soft, player=foreign.player, game_session=foreign, dedupe_key="1"
        )
    assert "game_session" in err.value.message_dict
    assert Match.objects.count() == 0


@pytest.mark.django_db
def test_ground_truth_takes_no_matches(group):
    truth = ground_truth(group, "soft")
    outcome = record(truth, "hard", game_session(group))
    assert outcome.reason == "closed" and Match.objects.count() == 0


@pytest.mark.django_db(transaction=True)
def test_concurrent_matches_for_one_label_are_counted_exactly(robot, share_group, settings):
    if connection.vendor != "postgresql":
        pytest.skip("real concurrency needs PostgreSQL (SQLite serialises writers)")
    group = share_group  # the label shows the majority share, checked below
    settings.LABELS_MAX_MATCHES_PER_PLAYER = None  # six matches per player
    label = label_request(robot[0], group, min_matches=10_000)
    players = [game_session(group) for _ in range(12)]
    per_thread = 6
    errors: list[BaseException] = []
    barrier = threading.Barrier(len(players))
    plan = {s.pk: ["soft", "hard", "soft", "medium", "soft", "hard"] for s in players}

    def play(session):
        from django.db import connection as thread_connection

        try:
            barrier.wait()
            for i, attribute in enumerate(plan[session.pk]):
                record(label, attribute, session, key=f"a{i}")
                record(label, attribute, session, key=f"a{i}")  # a resubmission: no effect
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)
        finally:
            thread_connection.close()

    threads = [threading.Thread(target=play, args=(s,)) for s in players]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    label.refresh_from_db()
    total = len(players) * per_thread
    assert label.matches == total
    assert Match.objects.filter(label=label).count() == total
    counts = dict(
        LabelAttributeCount.objects.filter(label=label).values_list("attribute__name", "count")
    )
    assert counts == {"soft": 3 * len(players), "hard": 2 * len(players), "medium": len(players)}
    assert label.attribute.name == "soft" and label.confidence == pytest.approx(0.5)


@pytest.mark.django_db(transaction=True)
def test_concurrent_acceptance_happens_once(robot, group, django_capture_on_commit_callbacks):
    if connection.vendor != "postgresql":
        pytest.skip("real concurrency needs PostgreSQL")
    from crowdplatform.webhooks.models import WebhookDelivery

    label = label_request(
        robot[0], group, min_matches=3, callback_url="http://127.0.0.1:9/never-called"
    )
    sessions = [game_session(group) for _ in range(8)]
    accepted: list[bool] = []
    barrier = threading.Barrier(len(sessions))

    def play(session):
        from django.db import connection as thread_connection

        try:
            barrier.wait()
            accepted.append(record(label, "soft", session, key="x").accepted)
        finally:
            thread_connection.close()

    import unittest.mock

    with unittest.mock.patch("crowdplatform.webhooks.services.delivery_enqueue"):
        threads = [threading.Thread(target=play, args=(s,)) for s in sessions]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    assert accepted.count(True) == 1
    label.refresh_from_db()
    assert label.status == "accepted" and label.matches == 3
    assert WebhookDelivery.objects.filter(subject=f"label:{label.pk}").count() == 1
