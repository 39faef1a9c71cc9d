"""Trust (issue 10): a label is accepted on a skill-weighted posterior over distinct
players, one match per player counts, new accounts weigh nothing until they have passed
honeypots, every decision keeps its evidence, and an accepted crowd label is known to
games only once confirmed."""

from __future__ import annotations

import math
from decimal import Decimal

import pytest

from crowdplatform.labels.models import Label, Match
from crowdplatform.labels.services.matches import MatchClaim, matches_record
from tests.labels.factories import game_session, label_request, player, record

pytestmark = pytest.mark.django_db


def _batch(label: Label, name: str, session, key: str = "a0", honeypots=None):
    attribute = label.group.attributes.get(name=name)
    return matches_record(
        player=session.player,
        game_session=session,
        claims=[MatchClaim(label.pk, attribute.pk, key)],
        honeypots=honeypots,
    )


def _record(path: str, label: Label, name: str, session, key: str = "a0"):
    """One match by either path: ``match_record`` or the game's batch ``matches_record``."""
    if path == "single":
        return record(label, name, session, key=key).reason
    return _batch(label, name, session, key).outcomes[0].reason


# --- labels from posteriors ------------------------------------------------------------------

# Two players of reliability 0.97 agreeing, three attributes (one-coin model, uniform
# prior): posterior = 0.97**2 / (0.97**2 + 2 * 0.015**2) = 0.999522...
TWO_AGREE = 0.97**2 / (0.97**2 + 2 * 0.015**2)


@pytest.mark.parametrize("path", ["single", "batch"])
@pytest.mark.parametrize(("threshold", "accepted"), [("0.9995", True), ("0.9996", False)])
def test_the_posterior_accepts_at_its_threshold_and_not_just_below_it(
    robot, group, path, threshold, accepted
):
    assert float(threshold) <= TWO_AGREE < float(threshold) + 1e-4 or not accepted
    label = label_request(robot[0], group, min_matches=2, accept_confidence=Decimal(threshold))
    assert _record(path, label, "soft", game_session(group)) == "recorded"
    label.refresh_from_db()
    assert label.status == "request"  # one player: too few, whatever their posterior
    assert label.decision["reason"] == "too_few_players"
    assert _record(path, label, "soft", game_session(group)) == "recorded"
    label.refresh_from_db()
    assert label.confidence == pytest.approx(TWO_AGREE)
    assert (label.status == Label.Status.ACCEPTED) is accepted
    assert label.decision["reason"] == ("accepted" if accepted else "below_confidence")


def test_skill_weighs_a_reliable_minority_over_an_unreliable_majority(robot, group):
    label = label_request(robot[0], group, min_matches=3, accept_confidence=Decimal("0.9"))
    for _ in range(3):
        record(label, "hard", game_session(group, player(reliability=0.4)))
    for _ in range(2):
        record(label, "soft", game_session(group, player(reliability=0.97)))
    label.refresh_from_db()
    # by share "hard" leads 3 to 2; by skill "soft" is accepted
    assert label.status == "accepted" and label.attribute.name == "soft"


def test_the_share_option_keeps_seed_001s_rule(robot, group, share_group, settings):
    """One player matching five times (no cap): the share rule accepts it, as the paper's
    does; the weighted rule needs five distinct players."""
    settings.LABELS_MAX_MATCHES_PER_PLAYER = None
    outcomes = {}
    for g in (share_group, group):
        label = label_request(robot[0], g, min_matches=5, accept_confidence=Decimal("0.8"))
        session = game_session(g, player(reliability=0.99))
        for k in range(5):
            record(label, "soft", session, key=f"k{k}")
        label.refresh_from_db()
        outcomes[g.aggregation] = (label.status, label.confidence, label.decision["rule"])
    assert outcomes["share"] == ("accepted", 1.0, "share")
    assert outcomes["weighted"][0] == "request" and outcomes["weighted"][2] == "posterior"


# --- one match per player ------------------------------------------------------------------


@pytest.mark.parametrize("path", ["single", "batch"])
def test_one_match_per_player_and_label_counts_across_sessions(robot, group, path):
    label = label_request(robot[0], group, min_matches=2, accept_confidence=Decimal("0.5"))
    someone = player()
    reasons = [_record(path, label, "hard", game_session(group, someone)) for _ in range(5)]
    assert reasons == ["recorded"] + ["capped"] * 4
    label.refresh_from_db()
    assert label.matches == 1 and label.status == "request"
    assert Match.objects.filter(label=label).count() == 1
    assert _record(path, label, "hard", game_session(group)) == "recorded"  # someone else
    label.refresh_from_db()
    assert label.status == "accepted" and label.decision["players"] == 2


# --- probation ------------------------------------------------------------------------------


@pytest.mark.parametrize("path", ["single", "batch"])
def test_five_fresh_accounts_agreeing_get_nothing_accepted(robot, group, path):
    label = label_request(robot[0], group, min_matches=5, accept_confidence=Decimal("0.5"))
    for _ in range(5):
        assert _record(path, label, "soft", game_session(group, player(trusted=False))) == (
            "recorded"
        )
    label.refresh_from_db()
    assert label.status == "request" and label.matches == 5  # stored ...
    assert set(Match.objects.filter(label=label).values_list("weight", flat=True)) == {0.0}
    assert label.decision["players"] == 0  # ... and weighing nothing
    assert len(label.decision["not_counted"]) == 5
    assert {e["why"] for e in label.decision["not_counted"]} == {"probation"}


def test_a_new_account_counts_from_its_third_right_honeypot_on_and_not_before(
    robot, group, settings
):
    settings.LABELS_PROBATION_HONEYPOTS = 3
    settings.LABELS_PROBATION_RELIABILITY = 0.7
    newcomer = player(trusted=False)
    labels = [
        label_request(robot[0], group, min_matches=1, accept_confidence=Decimal("0.75"))
        for _ in range(4)
    ]
    # the game passes its live honeypot counts (seen, right)
    for label, honeypots in zip(labels, [(0, 0), (2, 2), (3, 2), (3, 3)], strict=True):
        _batch(label, "soft", game_session(group, newcomer), honeypots=honeypots)
    weights = [Match.objects.get(label=lb).weight for lb in labels]
    # 3 of 3 right: reliability (3 + 1) / (3 + 2) = 0.8; 2 of 3: 0.6 < 0.7
    assert weights == [0.0, 0.0, 0.0, pytest.approx(0.8)]
    statuses = [Label.objects.get(pk=lb.pk).status for lb in labels]
    assert statuses == ["request", "request", "request", "accepted"]


def test_matches_made_on_probation_keep_weighing_nothing_after_qualifying(robot, group):
    newcomer = player(trusted=False)
    label = label_request(robot[0], group, min_matches=1, accept_confidence=Decimal("0.6"))
    _batch(label, "soft", game_session(group, newcomer), honeypots=(0, 0))
    _batch(label, "soft", game_session(group, player()), key="b")  # someone trusted: not 1st
    label.refresh_from_db()
    assert label.status == "accepted" and label.decision["players"] == 1
    assert [e["player"] for e in label.decision["not_counted"]] == [newcomer.pk]


# --- evidence -------------------------------------------------------------------------------


def test_an_accepted_label_records_the_rule_players_and_weights(robot, robot_api, group):
    label = label_request(robot[0], group, min_matches=2, accept_confidence=Decimal("0.95"))
    players = [player(), player(reliability=0.8)]
    for p in players:
        record(label, "hard", game_session(group, p))
    label.refresh_from_db()
    assert label.status == "accepted"
    decision = label.decision
    assert (decision["rule"], decision["acceptance"], decision["reason"]) == (
        "posterior",
        "weighted",
        "accepted",
    )
    assert [e["player"] for e in decision["evidence"]] == [p.pk for p in players]
    # the log-likelihood ratio each answer adds: log(r / ((1 - r) / 2))
    assert [e["weight"] for e in decision["evidence"]] == [
        pytest.approx(math.log(0.97 / 0.015), abs=1e-5),
        pytest.approx(math.log(0.8 / 0.1), abs=1e-5),
    ]
    assert decision["posterior"]["hard"] == pytest.approx(label.confidence, abs=1e-6)
    body = robot_api.get(f"/api/v1/label-requests/{label.pk}/").json()
    shown = body["decision"]
    assert shown["rule"] == "posterior" and shown["accepted"] is True
    assert [e["player"] for e in shown["evidence"]] == [1, 2]  # numbered, never account ids
    assert shown["not_counted"] == 0


def test_the_admin_shows_the_decision_and_confirms_labels(robot, group, admin_client):
    from crowdplatform.labels.selectors import labels_usable_as_known

    label = label_request(robot[0], group, min_matches=2, accept_confidence=Decimal("0.95"))
    for _ in range(2):
        record(label, "hard", game_session(group))
    page = admin_client.get(f"/admin/labels/label/{label.pk}/change/").content.decode()
    assert "rule <b>posterior</b>, acceptance <b>weighted</b>: accepted" in page
    assert not labels_usable_as_known(group).filter(pk=label.pk).exists()
    response = admin_client.post(
        "/admin/labels/label/", {"action": "confirm", "_selected_action": [label.pk]}
    )
    assert response.status_code == 302
    label.refresh_from_db()
    assert label.confirmed_at is not None
    assert labels_usable_as_known(group).filter(pk=label.pk).exists()


def test_the_cap_holds_apart_for_probation_so_a_qualified_player_still_counts_once(robot, group):
    newcomer = player(trusted=False)
    label = label_request(robot[0], group, min_matches=1, accept_confidence=Decimal("0.99"))
    on_probation = [
        _batch(label, "soft", game_session(group, newcomer), honeypots=(1, 1)).outcomes[0]
        for _ in range(2)
    ]
    assert [o.reason for o in on_probation] == ["recorded", "capped"]
    qualified = [
        _batch(label, "soft", game_session(group, newcomer), honeypots=(3, 3)).outcomes[0]
        for _ in range(2)
    ]
    assert [o.reason for o in qualified] == ["recorded", "capped"]
    weights = sorted(Match.objects.filter(label=label).values_list("weight", flat=True))
    assert weights == [0.0, pytest.approx(0.8)]
    label.refresh_from_db()
    assert label.decision["players"] == 1 and len(label.decision["not_counted"]) == 1
