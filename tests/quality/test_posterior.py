"""A request's label from who matched it: skill weights, distinct players, the share rule."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from crowdplatform.quality.dawid_skene import DawidSkene
from crowdplatform.quality.posterior import (
    PlayerSkill,
    decide,
    dedupe_matches,
    label_posterior,
)

STIFFNESS = ["soft", "medium", "hard"]


def test_dedupe_keeps_the_first_matches_of_each_player() -> None:
    matches = [("bot", "soft"), ("ann", "hard"), ("bot", "soft"), ("bot", "hard"), ("ann", "hard")]
    assert dedupe_matches(matches) == [("bot", "soft"), ("ann", "hard")]
    assert dedupe_matches(matches, per_player=2) == matches[:3] + [("ann", "hard")]
    assert dedupe_matches(matches, per_player=None) == matches
    with pytest.raises(ValueError):
        dedupe_matches(matches, per_player=0)


def test_one_scripted_account_cannot_accept_a_label_alone() -> None:
    # the attack: one fresh account, one session, five matches of a wrong label
    bot = [("bot", "soft")] * 5
    seed_rule = decide(bot, STIFFNESS, aggregation="share", per_player=None, min_matches=5)
    assert seed_rule.accepted and seed_rule.confidence == 1.0  # the paper's rule falls
    weighted = decide(bot, STIFFNESS, min_matches=5)
    assert not weighted.accepted
    assert weighted.reason == "too_few_players"
    assert weighted.players == 1 and weighted.matches == 1


def test_fresh_accounts_do_not_outvote_skilled_players() -> None:
    honest = {f"h{i}": PlayerSkill(reliability=0.9) for i in range(16)}
    matches = [(p, "hard") for p in honest] + [(f"bot{i}", "soft") for i in range(5)] * 4
    decision = decide(matches, STIFFNESS, honest, min_matches=5)
    assert decision.label == "hard" and decision.accepted
    # bots with no skill information weigh nothing at all
    bots = [e for e in decision.evidence if str(e.player).startswith("bot")]
    assert len(bots) == 5 and all(abs(e.weight) < 1e-12 for e in bots)
    # and five bots plus one honest player cannot accept "soft"
    few = [("h0", "hard")] + [(f"bot{i}", "soft") for i in range(5)]
    assert not decide(few, STIFFNESS, honest, min_matches=5).accepted
    # under the plain share rule with repeated matches they can
    swamp = [("h0", "hard")] + [(f"bot{i}", "soft") for i in range(5)] * 6
    share = decide(swamp, STIFFNESS, aggregation="share", per_player=None, min_matches=5)
    assert share.label == "soft" and share.confidence > 0.95 and share.accepted


def test_acceptance_needs_distinct_players() -> None:
    skilled = {p: PlayerSkill(reliability=0.99) for p in "abc"}
    two = decide([("a", "hard"), ("b", "hard")], STIFFNESS, skilled, min_matches=3)
    assert two.confidence > 0.99 and not two.accepted and two.reason == "too_few_players"
    repeated = decide([("a", "hard"), ("b", "hard")] * 3, STIFFNESS, skilled, min_matches=3)
    assert not repeated.accepted
    three = decide([("a", "hard"), ("b", "hard"), ("c", "hard")], STIFFNESS, skilled, min_matches=3)
    assert three.accepted and three.reason == "accepted" and three.rule == "posterior"


def test_posterior_acceptance_at_its_threshold() -> None:
    skills = {p: PlayerSkill(reliability=0.8) for p in "abcd"}
    matches = [("a", "hard"), ("b", "hard"), ("c", "hard"), ("d", "soft")]
    p = decide(matches, STIFFNESS, skills, accept_confidence=0.0).confidence
    assert 0.5 < p < 1.0
    assert decide(matches, STIFFNESS, skills, accept_confidence=p).accepted
    above = float(np.nextafter(p, 1.0))
    below = decide(matches, STIFFNESS, skills, accept_confidence=above)
    assert not below.accepted and below.reason == "below_confidence"
    # one-coin posterior by hand: 3 for hard, 1 for soft, r = 0.8, K = 3
    r, off = 0.8, 0.1
    hard, soft, medium = r**3 * off, off**3 * r, off**4
    assert p == pytest.approx(hard / (hard + soft + medium))


def test_skill_weighted_posterior_equals_dawid_skene_for_the_same_item() -> None:
    rng = np.random.default_rng(4)
    truth = rng.integers(0, 3, 200)
    acc = [0.95, 0.8, 0.6, 0.4, 0.34]
    rows = []
    for i in range(200):
        for w in rng.choice(5, size=3, replace=False):
            label = truth[i] if rng.random() < acc[w] else (truth[i] + rng.integers(1, 3)) % 3
            rows.append((i, int(w), int(label)))
    answers = np.array(rows)
    model = DawidSkene(n_classes=3).fit(answers)
    skills = {w: PlayerSkill(confusion=model.confusion_[w], answers=100) for w in range(5)}
    for item in (0, 17, 99):
        matches = [(int(w), STIFFNESS[int(lab)]) for i, w, lab in answers if i == item]
        post, _ = label_posterior(matches, STIFFNESS, skills, prior=model.class_prior_)
        assert post == pytest.approx(model.posterior_[item], abs=1e-4)


def test_a_confusion_matrix_from_few_answers_falls_back_to_the_reliability() -> None:
    confident_but_thin = PlayerSkill(confusion=np.eye(3) * 0.98 + 0.01 / 1.5, answers=2)
    post_thin, _ = label_posterior([("x", "soft")], STIFFNESS, {"x": confident_but_thin})
    assert post_thin == pytest.approx([1 / 3] * 3)  # no reliability either: no evidence
    with_rel = PlayerSkill(confusion=confident_but_thin.confusion, answers=2, reliability=0.6)
    post_rel, weights = label_posterior([("x", "soft")], STIFFNESS, {"x": with_rel})
    assert post_rel[0] == pytest.approx(0.6)
    assert weights[0] == pytest.approx(np.log(0.6 / 0.2))


def test_reliability_weighted_vote_when_nobody_has_skill_information() -> None:
    matches = [("a", "hard"), ("b", "hard"), ("c", "soft")]
    vote = decide(matches, STIFFNESS, min_matches=3, accept_confidence=0.6)
    assert vote.rule == "vote"
    assert vote.confidence == pytest.approx(2 / 3) and vote.accepted
    assert [e.weight for e in vote.evidence] == pytest.approx([1 / 3] * 3)
    strict = decide(matches, STIFFNESS, min_matches=3, accept_confidence=Fraction(7, 10))
    assert not strict.accepted
    tie = decide([("a", "hard"), ("b", "soft")], STIFFNESS, min_matches=2, accept_confidence=0.5)
    assert not tie.accepted and tie.reason == "tie"


def test_the_share_rule_is_seed_001s() -> None:
    matches = [(f"p{i}", "hard") for i in range(19)] + [("q", "soft")]
    decision = decide(matches, STIFFNESS, aggregation="share", min_matches=20)
    assert decision.rule == "share" and decision.accepted
    assert decision.confidence == 0.95 and decision.posterior["hard"] == 0.95
    assert not decide(matches[:-2], STIFFNESS, aggregation="share", min_matches=20).accepted
    empty = decide([], STIFFNESS, aggregation="share")
    assert empty.label is None and empty.reason == "no_matches"


def test_decision_records_its_evidence() -> None:
    skills = {"a": PlayerSkill(reliability=0.9), "b": PlayerSkill(reliability=0.5)}
    d = decide([("a", "hard"), ("b", "soft"), ("a", "soft")], STIFFNESS, skills, min_matches=1)
    assert [(e.player, e.label, e.matches) for e in d.evidence] == [
        ("a", "hard", 1),
        ("b", "soft", 1),
    ]
    assert d.evidence[0].weight > d.evidence[1].weight > 0
    assert set(d.posterior) == set(STIFFNESS)
    assert sum(d.posterior.values()) == pytest.approx(1.0)


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError):
        decide([("a", "rubber")], STIFFNESS, {"a": PlayerSkill(reliability=0.9)})
    with pytest.raises(ValueError):
        decide([("a", "hard")], STIFFNESS, accept_confidence=1.5)
    with pytest.raises(ValueError):
        decide([("a", "hard")], STIFFNESS, aggregation="count")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        label_posterior(
            [("a", "hard")], STIFFNESS, {"a": PlayerSkill(confusion=np.eye(2), answers=50)}
        )
