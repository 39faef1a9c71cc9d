"""The ring detector on a planted colluding ring."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

from crowdplatform.quality.dawid_skene import DawidSkene
from crowdplatform.quality.rings import find_rings, pair_agreements

IntArray = npt.NDArray[np.intp]


def planted_ring(
    seed: int,
    n_items: int = 1000,
    n_honest: int = 51,
    n_ring: int = 9,
    attacked_share: float = 0.2,
    n_classes: int = 4,
) -> tuple[IntArray, IntArray, set[int], IntArray]:
    """Honest workers 90 % right; a ring (15 % of accounts) takes 2 of the 5 slots of a
    fifth of the tasks and gives one agreed wrong label there, honest answers elsewhere."""
    rng = np.random.default_rng(seed)
    truth = rng.integers(0, n_classes, n_items)
    ring = list(range(n_honest, n_honest + n_ring))
    attacked = rng.random(n_items) < attacked_share
    rows = []
    for i in range(n_items):  # building test data
        if attacked[i]:
            workers = [*rng.choice(n_honest, 3, replace=False), *rng.choice(ring, 2, replace=False)]
        else:
            workers = list(rng.choice(n_honest + n_ring, 5, replace=False))
        wrong_agreed = (truth[i] + 1) % n_classes
        for w in workers:
            if attacked[i] and w >= n_honest:
                label = wrong_agreed
            elif rng.random() < 0.9:
                label = truth[i]
            else:
                label = (truth[i] + rng.integers(1, n_classes)) % n_classes
            rows.append((i, int(w), int(label)))
    return np.array(rows, dtype=np.intp), truth, set(ring), np.flatnonzero(attacked)


def test_the_planted_ring_is_found_and_nobody_else() -> None:
    answers, _, ring, attacked = planted_ring(seed=1)
    consensus = DawidSkene(n_classes=4).fit(answers).labels_
    rings = find_rings(answers, consensus)
    flagged = {m for r in rings for m in r.members}
    assert flagged == ring
    assert len(rings) == 1
    # the tasks to re-open: every attacked one (two ring members on each), plus those
    # where two members met by chance
    assert set(attacked.tolist()) <= set(rings[0].items)


def test_honest_pairs_agree_less_than_with_the_consensus() -> None:
    answers, _, ring, _ = planted_ring(seed=2)
    consensus = DawidSkene(n_classes=4).fit(answers).labels_
    pairs = pair_agreements(answers, consensus)
    honest = [p for p in pairs if p.u not in ring and p.v not in ring]
    inside = [p for p in pairs if p.u in ring and p.v in ring]
    assert np.mean([p.excess for p in honest]) < 0
    assert float(np.median([p.excess for p in inside])) > 0.3
    assert float(np.median([p.joint_deviations for p in inside])) >= 3
    # no honest pair passes all three thresholds of the detector
    assert not [
        p for p in honest if p.agreement >= 0.8 and p.excess >= 0.2 and p.joint_deviations >= 3
    ]


@pytest.mark.parametrize("seed", [5, 6, 7])
def test_the_ring_is_found_on_other_draws_too(seed: int) -> None:
    answers, _, ring, _ = planted_ring(seed=seed)
    consensus = DawidSkene(n_classes=4).fit(answers).labels_
    assert [set(r.members) for r in find_rings(answers, consensus)] == [ring]


def test_workers_who_simply_agree_because_they_are_right_are_not_a_ring() -> None:
    rng = np.random.default_rng(3)
    truth = rng.integers(0, 3, 300)
    rows = [(i, w, int(truth[i])) for i in range(300) for w in rng.choice(8, 3, replace=False)]
    answers = np.array(rows)
    assert find_rings(answers, truth) == []


def test_honest_workers_who_share_the_crowds_mistakes_are_not_a_ring() -> None:
    # two workers do every task; on the hard tenth everybody often picks the same wrong
    # answer, so the two deviate together a few times -- but no more than the crowd
    rng = np.random.default_rng(5)
    truth = rng.integers(0, 3, 300)
    hard = rng.random(300) < 0.15
    rows = []
    for i in range(300):
        for w in [0, 1, *rng.choice(np.arange(2, 30), 4, replace=False)]:
            p_wrong = 0.45 if hard[i] else 0.03
            label = (truth[i] + 1) % 3 if rng.random() < p_wrong else truth[i]
            rows.append((i, int(w), int(label)))
    answers = np.array(rows)
    consensus = DawidSkene(n_classes=3).fit(answers).labels_
    (pair,) = [p for p in pair_agreements(answers, consensus) if (p.u, p.v) == (0, 1)]
    assert pair.joint_deviations >= 3 and pair.agreement >= 0.8
    assert pair.excess < 0
    assert find_rings(answers, consensus) == []


def test_a_pair_that_agrees_only_now_and_then_is_left_to_the_skill_estimate() -> None:
    # two poor workers: right on 8 of 20 shared tasks, the same wrong answer on 6, and
    # different wrong answers on 6 -- agreement 0.7 with each other, 0.4 with everybody
    truth = np.zeros(20, dtype=np.intp)
    rows = [(i, w, 0) for i in range(20) for w in range(2, 6)]  # the crowd: all right
    for i in range(20):
        if i < 8:
            pair = (0, 0)
        elif i < 14:
            pair = (1, 1)
        else:
            pair = (2, 3)
        rows += [(i, 0, pair[0]), (i, 1, pair[1])]
    answers = np.array(rows)
    (p,) = [q for q in pair_agreements(answers, truth) if (q.u, q.v) == (0, 1)]
    assert p.agreement == pytest.approx(0.7) and p.excess == pytest.approx(0.3)
    assert p.joint_deviations == 6
    assert find_rings(answers, truth) == []  # agreement below 0.8: not a ring
    assert [r.members for r in find_rings(answers, truth, min_agreement=0.7)] == [(0, 1)]


def test_removing_the_ring_and_refitting_recovers_the_attacked_tasks() -> None:
    answers, truth, _, attacked = planted_ring(seed=4)
    consensus = DawidSkene(n_classes=4).fit(answers).labels_
    (ring,) = find_rings(answers, consensus)
    # drop the ring's answers on its tasks (those re-opened); keep the rest
    suspect = np.isin(answers[:, 1], ring.members) & np.isin(answers[:, 0], ring.items)
    kept = answers[~suspect]
    refit = DawidSkene(n_classes=4).fit(kept, n_items=len(truth)).labels_
    assert float(np.mean(refit == truth)) >= 0.98
    assert float(np.mean(refit[attacked] == truth[attacked])) >= 0.96


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError):
        find_rings(np.array([[0, 0]]), np.array([0]))
    with pytest.raises(ValueError):
        find_rings(np.array([[3, 0, 1]]), np.array([0]))
    with pytest.raises(ValueError):
        pair_agreements(np.array([[0, 0, 1]]), np.array([0]), min_common=0)
    assert find_rings(np.zeros((0, 3), dtype=int), np.array([], dtype=int)) == []
