"""The gold rules measured on a simulated crowd: honest workers pass, random clickers fail.

Seeded Monte Carlo, small and fast: every worker answers gold items one after another
and the spam rule is checked after each answer, as the platform does.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from crowdplatform.quality.spam import (
    GoldScore,
    account_trusted,
    is_spammer,
    is_spammer_wilson,
    ratings_match,
    score_gold_with,
)

Rule = Callable[[int, int], bool]


def blocked_within(passes: np.ndarray, rule: Rule) -> np.ndarray:
    """For each worker (row of pass/fail gold outcomes), whether the rule ever fires."""
    out = np.zeros(passes.shape[0], dtype=bool)
    for w, row in enumerate(passes):
        correct = np.cumsum(row)
        for n in range(1, row.size + 1):
            if rule(int(correct[n - 1]), n):
                out[w] = True
                break
    return out


def random_rate_gold(rng: np.random.Generator, n_workers: int, n_gold: int) -> np.ndarray:
    """Pass/fail of random clickers on rate gold (10 ratings 1..5, tolerant matching)."""
    gold = rng.integers(1, 6, size=(n_workers, n_gold, 10))
    answer = rng.integers(1, 6, size=(n_workers, n_gold, 10))
    return np.array(
        [
            [ratings_match(answer[w, g].tolist(), gold[w, g].tolist()) for g in range(n_gold)]
            for w in range(n_workers)
        ]
    )


def honest_rate_gold(
    rng: np.random.Generator, n_workers: int, n_gold: int, exact: float
) -> tuple[np.ndarray, np.ndarray]:
    """Honest raters: each rating equals gold with probability ``exact``, else is one
    off (clipped to 1..5); pass/fail under tolerant and under exact matching."""
    gold = rng.integers(1, 6, size=(n_workers, n_gold, 10))
    off = rng.choice([-1, 1], size=gold.shape)
    answer = np.where(rng.random(gold.shape) < exact, gold, np.clip(gold + off, 1, 5))
    tolerant = np.array(
        [
            [ratings_match(answer[w, g].tolist(), gold[w, g].tolist()) for g in range(n_gold)]
            for w in range(n_workers)
        ]
    )
    strict = (answer == gold).all(axis=2)
    return tolerant, strict


def wilson_rule(c: int, t: int) -> bool:
    return is_spammer_wilson(c, t)


def test_honest_workers_at_90_percent_are_almost_never_blocked() -> None:
    rng = np.random.default_rng(2024)
    passes = rng.random((2000, 60)) < 0.9
    rate = float(blocked_within(passes, wilson_rule).mean())
    assert rate <= 0.005
    # the old raw-error rule blocks a few percent of the same workers
    old = float(blocked_within(passes, lambda c, t: is_spammer(c, t)).mean())
    assert old > 0.01 and old > 5 * rate


def test_random_clickers_are_caught_within_20_gold_answers() -> None:
    rng = np.random.default_rng(7)
    passes = random_rate_gold(rng, 400, 20)
    caught = float(blocked_within(passes, wilson_rule).mean())
    assert caught >= 0.95
    # the honest-looking threshold alone does not do it: the same workers are not
    # caught if the bound is looser than the rule's
    lax = float(blocked_within(passes, lambda c, t: is_spammer_wilson(c, t, max_upper=0.1)).mean())
    assert lax < 0.5


def test_multiple_choice_gold_needs_a_higher_bound() -> None:
    rng = np.random.default_rng(8)
    clickers = rng.random((600, 20)) < 0.25  # 4 options, random
    honest = rng.random((1500, 60)) < 0.9
    default = float(blocked_within(clickers, wilson_rule).mean())
    raised: Rule = lambda c, t: is_spammer_wilson(c, t, max_upper=0.6)  # noqa: E731
    assert default < 0.6
    assert float(blocked_within(clickers, raised).mean()) >= 0.93
    assert float(blocked_within(honest, raised).mean()) <= 0.005


def test_tolerant_rate_gold_keeps_honest_raters_who_are_often_one_off() -> None:
    # the honest rater of the issue: agrees exactly 70 % of the time, else one off
    rng = np.random.default_rng(9)
    tolerant, strict = honest_rate_gold(rng, 600, 20, exact=0.7)
    with_tolerance = float(blocked_within(tolerant, wilson_rule).mean())
    exact_matching = float(blocked_within(strict, wilson_rule).mean())
    assert with_tolerance <= 0.005
    assert exact_matching >= 0.95  # exact comparison of ten ratings blocks them


def test_ratings_match_rule() -> None:
    gold = [3, 3, 3, 3, 3, 3, 3, 3, 3, 3]
    assert ratings_match([4, 2, 3, 3, 4, 2, 3, 3, 4, 2], gold)  # all within one
    assert ratings_match([5, 1, 3, 3, 3, 3, 3, 3, 3, 3], gold)  # 8 of 10
    assert not ratings_match([5, 1, 5, 3, 3, 3, 3, 3, 3, 3], gold)  # 7 of 10
    assert not ratings_match([3] * 9, gold)  # a rating missing
    assert not ratings_match([3, 3, 3, 3, 3, 3, 3, 3, 3, None], gold)  # type: ignore[list-item]
    assert ratings_match([5, 1, 5, 3, 3, 3, 3, 3, 3, 3], gold, min_share=0.7)
    assert not ratings_match([4] * 10, gold, tolerance=0)
    with pytest.raises(ValueError):
        ratings_match(gold, gold, min_share=1.5)


def test_score_gold_with_a_matcher() -> None:
    gold = {"g1": [3] * 10, "g2": [1] * 10}
    answers = {"g1": [4] * 10, "g2": [5] * 10, "x": [1] * 10}
    assert score_gold_with(answers, gold, ratings_match) == GoldScore(1, 2)


def test_wilson_spam_rule_boundaries() -> None:
    assert not is_spammer_wilson(0, 2)  # below min_gold: no verdict
    assert not is_spammer_wilson(0, 5)  # upper bound 0.43: not yet
    assert is_spammer_wilson(0, 6)  # upper bound 0.39
    assert not is_spammer_wilson(1, 10) and is_spammer_wilson(1, 11)
    assert not is_spammer_wilson(0, 6, min_gold=7)
    assert is_spammer_wilson(2, 5, max_upper=0.9)
    with pytest.raises(ValueError):
        is_spammer_wilson(3, 2)
    with pytest.raises(ValueError):
        is_spammer_wilson(1, 3, max_upper=0.0)


def test_new_account_gate() -> None:
    assert not account_trusted(0, 0)
    assert not account_trusted(2, 2)  # too few honeypots passed
    assert account_trusted(3, 3)
    assert account_trusted(3, 4)  # 0.75 exactly
    assert not account_trusted(3, 5)  # 0.6: unreliable
    assert account_trusted(6, 8)
    assert account_trusted(0, 0, min_passed=0)
    assert not account_trusted(4, 5, min_reliability=0.9)
    with pytest.raises(ValueError):
        account_trusted(1, 0)


def test_new_account_gate_keeps_bots_out_and_lets_honest_players_in() -> None:
    # players see honeypots one by one; matches count from the moment the gate opens
    rng = np.random.default_rng(10)

    def opened_after(accuracy: float, n: int = 15) -> list[int | None]:
        out: list[int | None] = []
        for _ in range(400):
            hits = rng.random(n) < accuracy
            seen_at = next(
                (k for k in range(1, n + 1) if account_trusted(int(hits[:k].sum()), k)), None
            )
            out.append(seen_at)
        return out

    honest = opened_after(0.9)
    guessing = opened_after(1 / 3)  # a bot guessing among three attributes
    assert sum(h is not None for h in honest) / len(honest) >= 0.97
    assert sum(h is not None and h <= 5 for h in honest) / len(honest) >= 0.8
    assert sum(g is not None for g in guessing) / len(guessing) <= 0.15
