"""Dawid–Skene EM: recovers planted worker skill and true labels where majority fails."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest

from crowdplatform.quality.dawid_skene import DawidSkene, encode_answers, encode_columns
from tests.quality.dawid_skene_reference import loop_reference, loop_reference_elbo

IntArray = npt.NDArray[np.intp]


def planted(
    seed: int,
    accuracies: list[float],
    n_items: int = 300,
    n_classes: int = 3,
    per_item: int = 5,
) -> tuple[IntArray, IntArray]:
    """Answers of workers with the given accuracies; errors uniform over wrong classes."""
    rng = np.random.default_rng(seed)
    truth = rng.integers(0, n_classes, size=n_items)
    acc = np.asarray(accuracies)
    rows = []
    for i in range(n_items):  # building test data, not the estimator's hot path
        for w in rng.choice(len(acc), size=per_item, replace=False):
            if rng.random() < acc[w]:
                label = truth[i]
            else:
                label = (truth[i] + rng.integers(1, n_classes)) % n_classes
            rows.append((i, w, label))
    return np.asarray(rows, dtype=np.intp), truth.astype(np.intp)


def majority_labels(answers: IntArray, n_items: int, n_classes: int) -> IntArray:
    votes = np.zeros((n_items, n_classes), dtype=np.intp)
    np.add.at(votes, (answers[:, 0], answers[:, 2]), 1)
    winners: IntArray = np.argmax(votes, axis=1).astype(np.intp)
    return winners


GOOD = [0.95, 0.9, 0.85, 0.8]
SPAMMERS = [1 / 3] * 8  # random answers over 3 classes


def test_beats_majority_vote_when_spammers_dominate() -> None:
    # 8 of 12 workers answer at random; an item's 5 answers mostly come from them
    answers, truth = planted(seed=7, accuracies=GOOD + SPAMMERS)
    model = DawidSkene(n_classes=3).fit(answers)
    ds_accuracy = float(np.mean(model.labels_ == truth))
    mv_accuracy = float(np.mean(majority_labels(answers, len(truth), 3) == truth))
    assert ds_accuracy >= mv_accuracy + 0.1  # here about 0.83 against 0.64
    assert ds_accuracy >= 0.8


def test_recovers_planted_worker_accuracies_better_than_agreement_with_majority() -> None:
    accuracies = np.array(GOOD + SPAMMERS)
    answers, truth = planted(seed=11, accuracies=list(accuracies), n_items=800)
    model = DawidSkene(n_classes=3).fit(answers)
    assert model.worker_accuracy_ == pytest.approx(accuracies, abs=0.12)
    assert float(np.mean(model.worker_accuracy_[len(GOOD) :])) == pytest.approx(1 / 3, abs=0.05)
    # the ranking separates every good worker from every spammer
    assert model.worker_accuracy_[: len(GOOD)].min() > model.worker_accuracy_[len(GOOD) :].max()
    # the naive skill estimate: how often a worker agrees with the majority vote
    mv = majority_labels(answers, len(truth), 3)
    agree = np.bincount(answers[:, 1], weights=mv[answers[:, 0]] == answers[:, 2])
    naive = agree / np.bincount(answers[:, 1])
    ds_error = float(np.mean(np.abs(model.worker_accuracy_ - accuracies)))
    naive_error = float(np.mean(np.abs(naive - accuracies)))
    assert ds_error < naive_error
    assert model.worker_answers_.sum() == len(answers)


def test_shapes_and_probabilities() -> None:
    answers, truth = planted(seed=3, accuracies=[0.9, 0.8, 0.7, 0.6, 0.5], n_items=50)
    model = DawidSkene(n_classes=3, n_iter=50).fit(answers)
    assert model.class_prior_.shape == (3,)
    assert model.confusion_.shape == (5, 3, 3)
    assert model.posterior_.shape == (50, 3)
    assert model.labels_.shape == (50,)
    assert model.worker_accuracy_.shape == (5,)
    assert np.allclose(model.confusion_.sum(axis=2), 1.0)
    assert np.allclose(model.posterior_.sum(axis=1), 1.0)
    assert math.isclose(model.class_prior_.sum(), 1.0)
    assert (model.confusion_ > 0).all()
    assert 1 <= model.n_iter_ <= 50
    assert math.isfinite(model.log_likelihood_)


def test_fit_returns_self_and_keeps_hyper_parameters() -> None:
    est = DawidSkene(n_iter=7, tol=1e-3, smoothing=0.5)
    assert est.get_params() == {
        "n_classes": None,
        "n_iter": 7,
        "tol": 1e-3,
        "smoothing": 0.5,
        "stopping": "log_likelihood",
    }
    assert not hasattr(est, "posterior_")
    assert est.fit(np.array([[0, 0, 0], [0, 1, 1]])) is est
    assert est.n_classes_ == 2 and est.n_items_ == 1 and est.n_workers_ == 2


def test_item_without_answers_gets_the_class_prior() -> None:
    answers = np.array([[0, 0, 1], [0, 1, 1], [2, 0, 0], [2, 1, 0], [3, 0, 1], [3, 1, 1]])
    model = DawidSkene(n_classes=2).fit(answers, n_items=5)
    assert model.posterior_.shape == (5, 2)
    assert np.allclose(model.posterior_[1], model.class_prior_)
    assert np.allclose(model.posterior_[4], model.class_prior_)
    assert model.labels_[[0, 2, 3]].tolist() == [1, 0, 1]


def test_unanimous_answers_are_near_certain() -> None:
    answers = np.array([[i, w, i % 3] for i in range(9) for w in range(4)])
    model = DawidSkene().fit(answers)
    assert model.labels_.tolist() == [i % 3 for i in range(9)]
    assert (model.posterior_.max(axis=1) > 0.99).all()
    assert (model.worker_accuracy_ > 0.9).all()
    assert model.converged_


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((0, 3), dtype=int),
        np.array([[0, 0]]),
        np.array([[0, 0, -1]]),
        np.array([[0.0, 0.0, 1.0]]),
        np.array([[0, 0, 3]]),  # label >= n_classes
    ],
)
def test_bad_input_is_refused(bad: npt.NDArray[np.generic]) -> None:
    with pytest.raises(ValueError):
        DawidSkene(n_classes=3).fit(bad)


@pytest.mark.parametrize(
    "params", [{"n_iter": 0}, {"smoothing": -0.1}, {"tol": -1.0}, {"stopping": "patience"}]
)
def test_bad_hyper_parameters_are_refused_at_fit(params: dict[str, float]) -> None:
    est = DawidSkene(**params)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        est.fit(np.array([[0, 0, 0]]))


def test_encode_answers_maps_ids_to_indices() -> None:
    triples, items, workers, labels = encode_answers(
        [("img-9", "alice", "cup"), ("img-9", "bob", "bowl"), ("img-4", "alice", "cup")],
        classes=["bowl", "cup", "plate"],
    )
    assert triples.tolist() == [[0, 0, 1], [0, 1, 0], [1, 0, 1]]
    assert items == ["img-9", "img-4"] and workers == ["alice", "bob"]
    assert labels == ["bowl", "cup", "plate"]
    with pytest.raises(ValueError):
        encode_answers([("i", "w", "spoon")], classes=["cup"])
    empty, *_ = encode_answers([])
    assert empty.shape == (0, 3)


def test_vectorised_em_equals_a_plain_loop_implementation() -> None:
    answers, _ = planted(seed=5, accuracies=[0.9, 0.7, 0.4, 0.34, 0.6], n_items=30, per_item=3)
    model = DawidSkene(n_classes=3, n_iter=25, tol=1e-9, smoothing=0.1).fit(answers)
    post, conf = loop_reference(answers, 3, 25, 1e-9, 0.1)
    assert np.allclose(model.posterior_, np.array(post), atol=1e-10)
    assert np.allclose(model.confusion_, np.array(conf), atol=1e-10)


# --- the unsmoothed estimator with the ELBO stopping rule (crowd-kit's) -----------------


def test_unsmoothed_elbo_em_equals_a_plain_loop_implementation() -> None:
    answers, _ = planted(seed=8, accuracies=[0.9, 0.7, 0.4, 0.34, 0.6], n_items=30, per_item=3)
    model = DawidSkene(n_classes=3, smoothing=0.0, stopping="elbo", tol=1e-7).fit(answers)
    post, conf, iterations, _ = loop_reference_elbo(answers, 3, 100, 1e-7)
    assert model.n_iter_ == iterations
    assert np.allclose(model.posterior_, np.array(post), atol=1e-9)
    assert np.allclose(model.confusion_, np.array(conf), atol=1e-9)
    # a label a worker never gave has probability 0, the others are positive
    given = np.zeros((5, 3), dtype=bool)
    given[answers[:, 1], answers[:, 2]] = True
    assert ((model.confusion_ > 0) == given[:, None, :]).all()
    # the ELBO never decreases (EM) and stopping happened when it improved < tol
    steps = np.diff(model.history_)
    assert (steps > -1e-12).all()
    assert model.converged_ and steps[-1] < 1e-7


def test_stopping_rule_is_the_elbo_tolerance() -> None:
    answers, _ = planted(seed=9, accuracies=[0.9, 0.7, 0.5, 0.4], n_items=60, per_item=3)
    loose = DawidSkene(n_classes=3, smoothing=0.0, stopping="elbo", tol=1e-2).fit(answers)
    tight = DawidSkene(n_classes=3, smoothing=0.0, stopping="elbo", tol=1e-9).fit(answers)
    assert loose.n_iter_ < tight.n_iter_
    assert loose.n_iter_ == loop_reference_elbo(answers, 3, 100, 1e-2)[2]


def test_elbo_values_equal_the_loop_reference_with_near_certain_items() -> None:
    # accurate workers and many answers: posteriors far below the 1e-10 clip, where the
    # entropy term counts the clip, not T log T
    answers, _ = planted(seed=15, accuracies=[0.99, 0.98, 0.97, 0.96], n_items=25, per_item=4)
    model = DawidSkene(n_classes=3, smoothing=0.0, stopping="elbo", tol=1e-9).fit(answers)
    assert (model.posterior_ < 1e-10).any()
    _, _, iterations, history = loop_reference_elbo(answers, 3, 100, 1e-9)
    assert model.n_iter_ == iterations
    assert np.allclose(model.history_, history, rtol=0, atol=1e-13)


def test_a_label_a_worker_never_gave_has_probability_zero_unsmoothed() -> None:
    # worker 0 only ever answers 0; workers 1 and 2 use every label
    answers = np.array(
        [(i, 0, 0) for i in range(6)] + [(i, w, i % 3) for i in range(6) for w in (1, 2)]
    )
    model = DawidSkene(n_classes=3, smoothing=0.0, stopping="elbo").fit(answers)
    assert (model.confusion_[0, :, 1:] == 0).all()
    assert np.allclose(model.confusion_[0, :, 0], 1.0)
    post, conf, _, _ = loop_reference_elbo(answers, 3, 100, 1e-5)
    assert np.allclose(model.confusion_, np.array(conf), atol=1e-12)
    capped = DawidSkene(n_classes=3, smoothing=0.0, stopping="elbo", tol=0.0, n_iter=4)
    assert capped.fit(answers).n_iter_ == 4 and not capped.converged_


@pytest.mark.parametrize("stopping", ["log_likelihood", "elbo"])
def test_known_truths_are_clamped_and_teach_the_confusions(stopping: str) -> None:
    # most workers swap the two classes on purpose: the majority (and EM started from
    # it) is wrong; a fifth of the items with known truth reveals the swap
    rng = np.random.default_rng(21)
    truth = rng.integers(0, 2, 200)
    rows = []
    for i in range(200):
        for w in rng.choice(5, size=3, replace=False):
            right = rng.random() < 0.9
            swapped = w < 4
            rows.append((i, w, int(truth[i]) if right != swapped else 1 - int(truth[i])))
    answers = np.array(rows)
    gold = {i: int(truth[i]) for i in range(0, 200, 5)}
    free = DawidSkene(n_classes=2, stopping=stopping).fit(answers)  # type: ignore[arg-type]
    clamped = DawidSkene(n_classes=2, stopping=stopping).fit(  # type: ignore[arg-type]
        answers, known_labels=gold
    )
    known_rows = np.array(sorted(gold))
    assert (clamped.posterior_[known_rows, truth[known_rows]] == 1.0).all()
    others = np.setdiff1d(np.arange(200), known_rows)
    assert float(np.mean(free.labels_[others] == truth[others])) < 0.3
    assert float(np.mean(clamped.labels_[others] == truth[others])) > 0.9
    assert (clamped.confusion_[:4, 0, 1] > 0.7).all()  # the swap, learnt
    # the same clamp given as an array of -1 / class
    as_array = np.full(200, -1)
    as_array[known_rows] = truth[known_rows]
    again = DawidSkene(n_classes=2, stopping=stopping).fit(  # type: ignore[arg-type]
        answers, known_labels=as_array
    )
    assert np.allclose(again.posterior_, clamped.posterior_)


def test_known_truths_match_the_loop_reference() -> None:
    answers, truth = planted(seed=12, accuracies=[0.9, 0.6, 0.4, 0.34], n_items=30, per_item=3)
    gold = {0: int(truth[0]), 7: int((truth[7] + 1) % 3), 11: int(truth[11])}
    model = DawidSkene(n_classes=3, smoothing=0.0, stopping="elbo", tol=1e-8).fit(
        answers, known_labels=gold
    )
    post, conf, iterations, _ = loop_reference_elbo(answers, 3, 100, 1e-8, known=gold)
    assert model.n_iter_ == iterations
    assert np.allclose(model.posterior_, np.array(post), atol=1e-9)
    assert np.allclose(model.confusion_, np.array(conf), atol=1e-9)
    assert model.labels_[7] == gold[7]  # a known truth wins even against the answers


@pytest.mark.parametrize("strategy", ["addition", "assign"])
def test_initial_confusion_from_a_prior_fit(strategy: str) -> None:
    answers, truth = planted(seed=13, accuracies=[0.9, 0.6, 0.4, 0.34], n_items=30, per_item=3)
    initial = np.zeros((4, 3, 3))
    initial[0] = np.eye(3) * 20 + 1  # worker 0 known to be good
    initial[3] = 5.0  # worker 3 known to answer at random
    model = DawidSkene(n_classes=3, smoothing=0.0, stopping="elbo", tol=1e-8).fit(
        answers,
        initial_confusion=initial,
        initial_strategy=strategy,  # type: ignore[arg-type]
    )
    post, conf, iterations, _ = loop_reference_elbo(
        answers, 3, 100, 1e-8, initial=initial.tolist(), strategy=strategy
    )
    assert model.n_iter_ == iterations
    assert np.allclose(model.posterior_, np.array(post), atol=1e-9)
    # the prior counts steer the start: one iteration from them differs from one without
    once = DawidSkene(n_classes=3, smoothing=0.0, stopping="elbo", n_iter=1)
    steered = once.fit(
        answers,
        initial_confusion=initial,
        initial_strategy=strategy,  # type: ignore[arg-type]
    ).posterior_.copy()
    assert not np.allclose(steered, once.fit(answers).posterior_)
    with pytest.raises(ValueError):
        DawidSkene(n_classes=3).fit(answers, initial_confusion=np.zeros((2, 3, 3)))
    with pytest.raises(ValueError):
        DawidSkene(n_classes=3).fit(answers, initial_confusion=-initial)


def test_bad_known_labels_are_refused() -> None:
    answers = np.array([[0, 0, 0], [1, 1, 1]])
    with pytest.raises(ValueError):
        DawidSkene(n_classes=2).fit(answers, known_labels={5: 0})
    with pytest.raises(ValueError):
        DawidSkene(n_classes=2).fit(answers, known_labels={0: 2})
    with pytest.raises(ValueError):
        DawidSkene(n_classes=2).fit(answers, known_labels=[0, 0, 0])


def test_duplicate_and_unsorted_answers_count_like_the_sorted_ones() -> None:
    answers, _ = planted(seed=14, accuracies=[0.9, 0.6, 0.5], n_items=40, per_item=2)
    doubled = np.concatenate([answers, answers[:10]])
    shuffled = doubled[np.random.default_rng(0).permutation(len(doubled))]
    a = DawidSkene(n_classes=3, n_iter=30, tol=0.0).fit(doubled)
    b = DawidSkene(n_classes=3, n_iter=30, tol=0.0).fit(shuffled)
    assert np.allclose(a.posterior_, b.posterior_, atol=1e-12)
    post, _ = loop_reference(doubled, 3, 30, 0.0, 0.01)
    assert np.allclose(a.posterior_, np.array(post), atol=1e-10)


def test_many_answers_per_item_do_not_overflow() -> None:
    # 400 unanimous answers: log-likelihoods far beyond exp's range
    answers = np.array([[i, w, i % 2] for i in range(4) for w in range(400)])
    model = DawidSkene(n_classes=2, smoothing=0.0, stopping="elbo").fit(answers)
    assert np.isfinite(model.posterior_).all()
    assert model.labels_.tolist() == [0, 1, 0, 1]


# --- vectorised encoding ----------------------------------------------------------------


@pytest.mark.parametrize(
    "ids",
    [
        [7, 3, 7, 9, 3, 1000],  # integers, a compact range
        [10**12, 5, 10**12, -3],  # a wide range
        [1, 2, 2, 3, 3, 3],  # sorted
        ["b", "a", "b", "c"],
        [1, "1", 1, "x"],  # mixed: 1 and "1" stay different
        [(1, "a"), (2, "b"), (1, "a")],  # tuple ids
    ],
)
def test_encode_columns_maps_ids_like_a_dict_in_order_of_first_use(ids: list[object]) -> None:
    n = len(ids)
    triples, items, workers, labels = encode_columns(ids, ids[::-1], ids)
    for col, got in ((0, items), (2, labels)):
        expect: dict[object, int] = {}
        codes = [expect.setdefault(v, len(expect)) for v in ids]
        assert triples[:, col].tolist() == codes
        assert got == list(expect)
    assert [workers[c] for c in triples[:, 1]] == ids[::-1]
    assert triples.shape == (n, 3)
    as_array = encode_columns(np.asarray(ids[:3] * 2), ids[:6], ids[:6]) if n >= 6 else None
    if as_array is not None and isinstance(ids[0], int) and isinstance(ids[1], int):
        assert as_array[1] == list(dict.fromkeys(ids[:3] * 2))


def test_encode_columns_large_int_arrays_agree_with_the_tuple_encoder() -> None:
    rng = np.random.default_rng(3)
    items = rng.integers(100, 5000, 3000)
    workers = rng.integers(0, 40, 3000)
    labels = rng.integers(0, 3, 3000)
    fast = encode_columns(items, workers, labels, classes=[2, 0, 1])
    slow = encode_answers(
        zip(items.tolist(), workers.tolist(), labels.tolist(), strict=True), classes=[2, 0, 1]
    )
    assert np.array_equal(fast[0], slow[0])
    assert fast[1:] == slow[1:]
    with pytest.raises(ValueError):
        encode_columns([1, 2], [1], [1, 2])
