"""Grouping consensus: signed links from bins, correlation clustering, ARI."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from sklearn.metrics import adjusted_rand_score

from crowdplatform.quality.partition import (
    PartitionConsensus,
    adjusted_rand_index,
    disagreement,
    partition_ari,
    signed_graph,
    trivial_partition,
    worker_ari,
)


def _bins(items, labels) -> list[list]:
    out: dict = {}
    for item, label in zip(items, labels, strict=True):
        out.setdefault(label, []).append(item)
    return list(out.values())


def _planted(seed: int, sizes=(22, 20, 18, 18, 16, 15, 4, 2), rounds=6, tray=20, spam=0.1):
    """Crops of planted objects, shown in shuffled trays of 20, each crop ``rounds`` times.

    A good answer misplaces each crop with probability 3 % (into another bin or a new
    one: about every second tray has a slip); a spam answer (probability ``spam``)
    throws crops into 1-4 bins at random.
    """
    rng = np.random.default_rng(seed)
    truth = np.repeat(np.arange(len(sizes)), sizes)
    names = [f"crop{i}" for i in range(truth.size)]
    answers, is_spam = [], []
    for _ in range(rounds):
        order = rng.permutation(truth.size)
        for start in range(0, truth.size, tray):
            ids = order[start : start + tray]
            labels = truth[ids].copy()
            spammer = rng.random() < spam
            if spammer:
                labels = rng.integers(0, int(rng.integers(1, 5)), ids.size)
            else:
                slip = rng.random(ids.size) < 0.03
                labels[slip] = rng.integers(0, len(sizes) + 3, int(slip.sum()))
            answers.append(_bins([names[i] for i in ids], labels.tolist()))
            is_spam.append(spammer)
    return names, truth, answers, np.array(is_spam)


def _slow_cost(answers, clusters: dict) -> float:
    """Disagreements counted pair by pair, answer by answer."""
    cost = 0.0
    for answer in answers:
        where = {item: b for b, members in enumerate(answer) for item in members}
        for a, b in itertools.combinations(where, 2):
            same_bin = where[a] == where[b]
            same_cluster = clusters[a] == clusters[b]
            cost += same_bin != same_cluster
    return cost


# ------------------------------------------------------------------------------ ARI


def test_adjusted_rand_index_matches_scikit_learn() -> None:
    rng = np.random.default_rng(0)
    cases = [([], []), ([1], [2]), ([0, 0, 0], [1, 1, 1]), ([0, 1, 2], [0, 1, 2])]
    cases += [([0, 1, 2, 3], [0, 0, 0, 0]), ([0, 0, 1, 1], [0, 1, 0, 1])]
    for _ in range(200):
        n = int(rng.integers(2, 60))
        a = rng.integers(0, int(rng.integers(1, 8)), n)
        b = a.copy() if rng.random() < 0.2 else rng.integers(0, int(rng.integers(1, 8)), n)
        cases.append((a.tolist(), b.tolist()))
    for a, b in cases:
        assert adjusted_rand_index(a, b) == pytest.approx(adjusted_rand_score(a, b), abs=1e-12)
    # Labels are names, not numbers; permuting them changes nothing.
    assert adjusted_rand_index(["x", "x", "y"], [7, 7, 3]) == 1.0
    with pytest.raises(ValueError):
        adjusted_rand_index([0, 1], [0])


def test_partition_ari_compares_on_shared_items_like_a_gold_check() -> None:
    gold = [["a", "b", "c"], ["d", "e"], ["z"]]
    assert partition_ari([["b", "a", "c"], ["e", "d"]], gold) == 1.0
    swapped = [["a", "b", "d"], ["c", "e"]]
    assert partition_ari(swapped, gold) == pytest.approx(
        adjusted_rand_score([0, 0, 0, 1, 1], [0, 0, 1, 0, 1])
    )


# ----------------------------------------------------------------------------- graph


def test_signed_graph_counts_links_by_hand() -> None:
    answers = [
        [["a", "b"], ["c"]],  # a+b, a-c, b-c
        [["a", "c"], ["b"], ["d"]],  # a+c, a-b, a-d, b-c, b-d, c-d
    ]
    items, positive, negative = signed_graph(answers, sample_weight=[1.0, 2.0])
    assert items == ["a", "b", "c", "d"]
    p, n = positive.toarray(), negative.toarray()
    assert (p == p.T).all() and (n == n.T).all() and not p.diagonal().any()
    a, b, c, d = range(4)
    assert (p[a, b], n[a, b]) == (1.0, 2.0)
    assert (p[a, c], n[a, c]) == (2.0, 1.0)
    assert (p[b, c], n[b, c]) == (0.0, 3.0)
    assert (p[a, d], n[a, d], n[b, d], n[c, d]) == (0.0, 2.0, 2.0, 2.0)
    with pytest.raises(ValueError, match="more than one place"):
        signed_graph([[["a"], ["a", "b"]]])
    with pytest.raises(ValueError):
        signed_graph(answers, sample_weight=[1.0])


# ------------------------------------------------------------------------ clustering


@pytest.mark.parametrize("seed", [0, 2, 3])
def test_planted_clusters_are_recovered_and_small_ones_dropped(seed: int) -> None:
    """Six objects of 15-22 crops and two of 4 and 2 crops (a pair of tiny objects could
    merge into one cluster of 6, so they are kept apart in size). Measured over seeds
    0-59, every assertion here holds for 56 of them: in the other four a tiny object's
    crops were outvoted by spam links into a cluster of 5-6 or into a big object."""
    names, truth, answers, is_spam = _planted(seed)
    model = PartitionConsensus(random_state=seed).fit(answers)
    label_of = dict(zip(model.items_, model.labels_, strict=True))
    truth_of = dict(zip(names, truth, strict=True))
    big = [n for n in names if truth_of[n] < 6]
    small = [n for n in names if truth_of[n] >= 6]
    assert len(model.clusters_) == 6
    assert all(len(c) >= 5 for c in model.clusters_)
    # The six real objects come back (a few slips allowed) ...
    ari = adjusted_rand_index([truth_of[n] for n in big], [label_of[n] for n in big])
    assert ari >= 0.9
    # ... and the crops of the objects with 4 and 2 crops are dropped.
    assert all(label_of[n] == -1 for n in small)
    # Every answer is scored; spammers score far below careful workers.
    assert model.partition_ari_.shape == (len(answers),)
    assert model.partition_ari_[is_spam].mean() < 0.5 < model.partition_ari_[~is_spam].mean()


def test_worker_ari_averages_each_workers_answers() -> None:
    names, truth, answers, is_spam = _planted(0)
    model = PartitionConsensus(random_state=0).fit(answers)
    workers = ["spammer" if s else f"w{i % 3}" for i, s in enumerate(is_spam)]
    scores = worker_ari(model.partition_ari_, workers)
    assert set(scores) == set(workers)
    assert scores["spammer"] == pytest.approx(model.partition_ari_[is_spam].mean())
    assert scores["spammer"] < min(v for k, v in scores.items() if k != "spammer")
    weighted = worker_ari([1.0, 0.0], ["a", "a"], sizes=[3, 1])
    assert weighted == {"a": 0.75}
    with pytest.raises(ValueError):
        worker_ari([1.0], ["a", "b"])


def test_min_size_is_configurable() -> None:
    names, truth, answers, _ = _planted(4)
    keep_all = PartitionConsensus(min_size=1, random_state=0).fit(answers)
    assert len(keep_all.clusters_) > 6 and (keep_all.labels_ >= 0).all()
    assert np.array_equal(keep_all.labels_, keep_all.raw_labels_)
    strict = PartitionConsensus(min_size=19, random_state=0).fit(answers)
    assert all(len(c) >= 19 for c in strict.clusters_) and len(strict.clusters_) < 6


def test_disagreement_is_what_the_answers_say_and_no_single_move_lowers_it() -> None:
    names, truth, answers, _ = _planted(5, sizes=(8, 7, 6, 5), tray=10, rounds=3)
    model = PartitionConsensus(min_size=1, random_state=0).fit(answers)
    clusters = dict(zip(model.items_, model.raw_labels_.tolist(), strict=True))
    assert model.disagreement_ == _slow_cost(answers, clusters)
    assert model.disagreement_ == disagreement(model.raw_labels_, model.positive_, model.negative_)
    # A local optimum: moving any one crop to another cluster or alone costs as much or more.
    targets = set(clusters.values()) | {-1}
    for item in model.items_[:12]:
        for target in targets:
            moved = dict(clusters)
            moved[item] = target
            assert _slow_cost(answers, moved) >= model.disagreement_


def test_tiny_cases_reach_the_exact_optimum() -> None:
    """Against brute force over every partition of 6 items (203 of them)."""

    def all_partitions(items):
        if not items:
            yield []
            return
        first, rest = items[0], items[1:]
        for part in all_partitions(rest):
            for k in range(len(part)):
                yield part[:k] + [[first, *part[k]]] + part[k + 1 :]
            yield [[first], *part]

    rng = np.random.default_rng(3)
    items = list("abcdef")
    for _ in range(20):
        answers = []
        for _ in range(4):
            seen = [i for i in items if rng.random() < 0.8]
            answers.append(_bins(seen, rng.integers(0, 3, len(seen)).tolist()))
        model = PartitionConsensus(min_size=1, random_state=0).fit(answers)
        present = model.items_
        best = min(
            _slow_cost(answers, {i: k for k, b in enumerate(p) for i in b})
            for p in all_partitions(present)
        )
        assert model.disagreement_ == best


def test_worker_weights_tip_the_clustering() -> None:
    one = [["a", "b", "c", "d", "e"], ["f", "g", "h", "i", "j"]]
    other = [["a", "b", "c", "f", "g"], ["d", "e", "h", "i", "j"]]
    answers = [one, other, other]
    plain = PartitionConsensus(min_size=1, random_state=0).fit(answers)
    trusted = PartitionConsensus(min_size=1, random_state=0).fit(answers, sample_weight=[3, 1, 1])
    as_sets = lambda model: sorted(sorted(c) for c in model.clusters_)  # noqa: E731
    assert as_sets(plain) == sorted(sorted(b) for b in other)
    assert as_sets(trusted) == sorted(sorted(b) for b in one)


def test_same_seed_same_result_and_clusters_largest_first() -> None:
    _, _, answers, _ = _planted(6)
    a = PartitionConsensus(random_state=3).fit(answers)
    b = PartitionConsensus(random_state=3).fit(answers)
    assert a.clusters_ == b.clusters_
    sizes = [len(c) for c in a.clusters_]
    assert sizes == sorted(sizes, reverse=True)


def test_trivial_partitions_need_gold_to_be_called_trivial() -> None:
    gold = [["a", "b"], ["c", "d"], ["e"]]
    assert "one bin" in (trivial_partition([["a", "b", "c", "e"]], gold) or "")
    assert trivial_partition([["a", "b"]], gold) is None  # one bin, and rightly so
    assert "own" in (trivial_partition([["a"], ["b"], ["c"]], gold) or "")
    assert trivial_partition([["a"], ["c"], ["e"]], gold) is None
    assert trivial_partition([["a", "b"], ["c", "d", "e"]], gold) is None
    assert trivial_partition([["a"]], gold) is None
