"""Dawid–Skene EM: recovers planted worker skill and true labels where majority fails."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest

from crowdplatform.quality.dawid_skene import DawidSkene, encode_answers
from tests.quality.dawid_skene_reference import loop_reference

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
    assert est.get_params() == {"n_classes": None, "n_iter": 7, "tol": 1e-3, "smoothing": 0.5}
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


@pytest.mark.parametrize("params", [{"n_iter": 0}, {"smoothing": 0.0}, {"tol": -1.0}])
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
