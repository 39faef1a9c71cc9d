"""matches_record: a batch of matches ends exactly where match_record, called once per
match, ends -- counts, label, reasons, acceptance and its webhook -- in a few statements,
also when the label changed after the batch's snapshot was read."""

from __future__ import annotations

import json
import random
import threading
from decimal import Decimal

import pytest
from django.core.exceptions import ValidationError
from django.db import connection, transaction
from django.test.utils import CaptureQueriesContext

from crowdplatform.labels.models import Label, LabelAttributeCount, Match
from crowdplatform.labels.services.matches import (
    MatchClaim,
    label_snapshots,
    matches_preview,
    matches_record,
)
from crowdplatform.quality.majority import majority
from crowdplatform.webhooks.models import WebhookDelivery
from tests.labels.factories import (
    game_session,
    ground_truth,
    label_request,
    platform_group,
    player,
    record,
)


@pytest.fixture(autouse=True)
def _no_cap(settings):
    """These tests play several matches of one label in one batch by one player: no cap
    (the default cap of 1 is tested in test_trust.py and where a test sets it)."""
    settings.LABELS_MAX_MATCHES_PER_PLAYER = None


TRANSACTION_CONTROL = ("SAVEPOINT", "RELEASE SAVEPOINT", "ROLLBACK TO SAVEPOINT", "BEGIN", "COMMIT")


def _statements(ctx) -> list[str]:
    return [q["sql"] for q in ctx.captured_queries if not q["sql"].startswith(TRANSACTION_CONTROL)]


def _state(label: Label) -> dict:
    label.refresh_from_db()
    counts = dict(
        LabelAttributeCount.objects.filter(label=label).values_list("attribute__name", "count")
    )
    return {
        "status": label.status,
        "matches": label.matches,
        "confidence": label.confidence,
        "attribute": label.attribute.name if label.attribute_id else None,
        "accepted": label.accepted_at is not None,
        "counts": {k: v for k, v in counts.items() if v},
        "rows": Match.objects.filter(label=label).count(),
        "deliveries": WebhookDelivery.objects.filter(subject=f"label:{label.pk}").count(),
    }


def _claims(group, label, names: list[str], start: int = 0) -> list[MatchClaim]:
    ids = dict(group.attributes.values_list("name", "pk"))
    return [MatchClaim(label.pk, ids[n], f"a{start + i}") for i, n in enumerate(names)]


def _twin_labels(robot, group, rng: random.Random) -> tuple[Label, Label]:
    """Two labels with the same thresholds, hints and history of earlier matches."""
    names = ["soft", "medium", "hard"]
    kwargs = {
        "min_matches": rng.randint(2, 7),
        "accept_confidence": Decimal(rng.choice(["0.5", "0.6", "0.75", "1"])),
        "callback_url": "https://robot.example.org/hook",
    }
    if rng.random() < 0.3:
        kwargs["hints"] = rng.sample(names, 2)
    twins = (label_request(robot, group, **kwargs), label_request(robot, group, **kwargs))
    history = [rng.choice(names) for _ in range(rng.randint(0, 3))]
    for label in twins:
        for name in history:
            record(label, name, game_session(group))
    return twins


@pytest.mark.django_db
@pytest.mark.parametrize("seed", range(12))
def test_a_batch_ends_where_one_match_at_a_time_ends(robot, group, settings, seed):
    rng = random.Random(seed)
    settings.LABELS_MAX_MATCHES_PER_PLAYER = rng.choice([None, 1, 2, 3])
    pairs = [_twin_labels(robot[0], group, rng) for _ in range(rng.randint(1, 3))]
    if rng.random() < 0.3:  # ground truth takes no matches
        truth = ground_truth(group, "soft")
        pairs.append((truth, ground_truth(group, "soft")))
    someone = player()
    batch_session, reference_session = game_session(group, someone), game_session(group, someone)
    ids = dict(group.attributes.values_list("name", "pk"))
    plan = [(rng.randrange(len(pairs)), rng.choice(list(ids))) for _ in range(rng.randint(1, 9))]
    claims = [MatchClaim(pairs[p][0].pk, ids[name], f"a{i}") for i, (p, name) in enumerate(plan)]

    outcome = matches_record(player=someone, game_session=batch_session, claims=claims)
    reasons = []
    for p in range(len(pairs)):  # the reference: one call per match, label by label
        for i, (q, name) in enumerate(plan):
            if q == p:
                got = record(pairs[p][1], name, reference_session, key=f"a{i}")
                reasons.append((i, got.reason))
    assert [o.reason for o in outcome.outcomes] == [r for _, r in sorted(reasons)]
    assert outcome.recorded == sum(r == "recorded" for _, r in reasons)
    for batch_label, reference_label in pairs:
        assert _state(batch_label) == _state(reference_label)


@pytest.mark.django_db
def test_resubmitting_a_batch_records_nothing_new(robot, group):
    label = label_request(robot[0], group, min_matches=100)
    session = game_session(group)
    claims = _claims(group, label, ["soft", "hard", "soft"])
    first = matches_record(player=session.player, game_session=session, claims=claims)
    again = matches_record(player=session.player, game_session=session, claims=claims)
    assert first.recorded == 3 and again.recorded == 0
    assert {o.reason for o in again.outcomes} == {"duplicate"}
    doubled = claims[:1] * 2  # the same key twice in one batch counts once
    other = game_session(group)
    assert matches_record(player=other.player, game_session=other, claims=doubled).recorded == 1
    assert _state(label)["matches"] == 4 and _state(label)["rows"] == 4


@pytest.mark.django_db
def test_a_label_that_changed_after_the_snapshot_is_recomputed_under_its_lock(robot, share_group):
    group = share_group
    label = label_request(robot[0], group, min_matches=100)
    session = game_session(group)
    snapshots = label_snapshots([label.pk], player_id=session.player_id)
    record(label, "hard", game_session(group))  # another player, after the snapshot
    record(label, "hard", game_session(group))
    claims = _claims(group, label, ["soft", "soft", "soft"])
    assert matches_preview(claims, snapshots, player_id=session.player_id) == 3
    outcome = matches_record(
        player=session.player, game_session=session, claims=claims, snapshots=snapshots
    )
    assert outcome.recorded == 3
    state = _state(label)
    assert state["counts"] == {"soft": 3, "hard": 2} and state["matches"] == 5 == state["rows"]
    assert state["attribute"] == "soft" and state["confidence"] == pytest.approx(3 / 5)


@pytest.mark.django_db
def test_a_label_accepted_after_the_snapshot_takes_no_more_matches(robot, group):
    label = label_request(
        robot[0], group, min_matches=2, callback_url="https://robot.example.org/hook"
    )
    session = game_session(group)
    snapshots = label_snapshots([label.pk], player_id=session.player_id)
    record(label, "hard", game_session(group))
    assert record(label, "hard", game_session(group)).accepted
    claims = _claims(group, label, ["soft", "soft"])
    outcome = matches_record(
        player=session.player, game_session=session, claims=claims, snapshots=snapshots
    )
    assert outcome.recorded == 0 and {o.reason for o in outcome.outcomes} == {"closed"}
    assert outcome.accepted == []
    state = _state(label)
    assert state["counts"] == {"hard": 2} and state["rows"] == 2 and state["deliveries"] == 1


@pytest.mark.django_db
def test_acceptance_inside_a_batch_closes_the_label_for_the_rest_of_it(robot, share_group):
    group = share_group  # three matches of one player: only the share rule accepts them
    label = label_request(
        robot[0], group, min_matches=3, callback_url="https://robot.example.org/hook"
    )
    session = game_session(group)
    claims = _claims(group, label, ["soft"] * 5)
    outcome = matches_record(player=session.player, game_session=session, claims=claims)
    assert [o.reason for o in outcome.outcomes] == ["recorded"] * 3 + ["closed"] * 2
    assert outcome.accepted == [label.pk]
    state = _state(label)
    assert state["status"] == "accepted" and state["matches"] == 3 and state["deliveries"] == 1
    body = json.loads(WebhookDelivery.objects.get(subject=f"label:{label.pk}").body)
    assert body["label"]["counts"] == {"soft": 3} and body["label"]["status"] == "accepted"


@pytest.mark.django_db
def test_claims_that_do_not_fit_are_refused_and_nothing_is_written(robot, group):
    other = platform_group(name="object-type", attributes=["fork", "knife"])
    label = label_request(robot[0], group)
    session = game_session(group)
    fork = other.attributes.get(name="fork")
    soft = _claims(group, label, ["soft"])
    with pytest.raises(ValidationError) as err:
        matches_record(
            player=session.player,
            game_session=session,
            claims=soft + [MatchClaim(label.pk, fork.pk, "a9")],
        )
    assert "attribute" in err.value.message_dict
    with pytest.raises(ValidationError) as err:
        matches_record(player=player(), game_session=session, claims=soft)
    assert "player" in err.value.message_dict
    foreign = game_session(other)
    with pytest.raises(ValidationError) as err:
        matches_record(player=foreign.player, game_session=foreign, claims=soft)
    assert "game_session" in err.value.message_dict
    assert Match.objects.count() == 0 and _state(label)["matches"] == 0


@pytest.mark.django_db
def test_a_batch_costs_one_update_per_label_one_insert_and_one_counts_upsert(robot, group):
    labels = [label_request(robot[0], group, min_matches=100) for _ in range(3)]
    session = game_session(group)
    claims = []
    for k, label in enumerate(labels):
        claims += _claims(group, label, ["soft", "hard", "soft"][: k + 1], start=10 * k)
    snapshots = label_snapshots([lb.pk for lb in labels], player_id=session.player_id)
    with CaptureQueriesContext(connection) as ctx:
        outcome = matches_record(
            player=session.player,
            game_session=session,
            claims=claims,
            snapshots=snapshots,
            keys_are_new=True,
        )
    assert outcome.recorded == 6
    assert len(_statements(ctx)) == len(labels) + 2, _statements(ctx)
    assert [_state(lb)["matches"] for lb in labels] == [1, 2, 3]


@pytest.mark.django_db(transaction=True)
def test_concurrent_batches_with_stale_snapshots_are_counted_exactly(robot, share_group):
    if connection.vendor != "postgresql":
        pytest.skip("real concurrency needs PostgreSQL (SQLite serialises writers)")
    group = share_group  # the label shows the majority share, checked below
    labels = [label_request(robot[0], group, min_matches=10_000) for _ in range(2)]
    ids = dict(group.attributes.values_list("name", "pk"))
    sessions = [game_session(group) for _ in range(6)]
    rounds = 8
    errors: list[BaseException] = []
    barrier = threading.Barrier(len(sessions))

    def play(n: int, session) -> None:
        from django.db import connection as thread_connection

        rng = random.Random(n)
        try:
            barrier.wait()
            for r in range(rounds):
                chosen = rng.sample(labels, rng.randint(1, 2))
                snapshots = label_snapshots([lb.pk for lb in chosen], player_id=session.player_id)
                claims = [
                    MatchClaim(lb.pk, ids[rng.choice(list(ids))], f"a{r}-{i}")
                    for i, lb in enumerate(sorted(chosen * 2, key=lambda lb: lb.pk))
                ]
                with transaction.atomic():
                    matches_record(
                        player=session.player,
                        game_session=session,
                        claims=claims,
                        snapshots=snapshots,
                        keys_are_new=True,
                    )
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)
        finally:
            thread_connection.close()

    threads = [threading.Thread(target=play, args=(n, s)) for n, s in enumerate(sessions)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    for label in labels:
        state = _state(label)
        assert state["rows"] == state["matches"] == sum(state["counts"].values()) > 0
        expected = majority(state["counts"])
        assert state["attribute"] == expected.winner
        assert state["confidence"] == pytest.approx(expected.confidence)
