"""A request's label from who matched it: skill-weighted posterior and acceptance.

The game (seed 001 §2.1) records matches ``(player, attribute)`` for a label request;
seed 001 accepts the most common attribute once its *share* of the matches reaches a
threshold. A share of matches counts scripted repeats and fresh accounts as much as
proven players. Here each player's answer is weighed by their skill
(Dawid–Skene, :mod:`crowdplatform.quality.dawid_skene`, seed 002 §II-C):

* **Dedupe** (:func:`dedupe_matches`): at most ``per_player`` matches (default 1) of one
  player count for one request, however many sessions they play; the first ones count.
* **Posterior** (rule ``"posterior"``): with a confusion matrix ``π_p[k, l]`` per
  player (P(answers ``l`` | truth ``k``)), the label posterior is
  ``P(k | answers) ∝ prior[k] · Π_p π_p[k, l_p]``. A player whose matrix rests on fewer
  than ``min_skill_answers`` answers, or who has none, is described by their
  reliability ``r`` alone (one-coin model: ``π[k, k] = r``, the rest ``(1 - r)/(K - 1)``);
  a player with neither counts with ``default_reliability`` (default ``1/K``: no
  evidence at all, so unknown accounts cannot move a label). Probabilities are clipped
  to ``[1e-6, 1 - 1e-6]`` so that no single player is ever infallible.
* **Vote** (rule ``"vote"``): when fewer than ``min_skilled`` of the players have any
  skill information, a reliability-weighted vote: ``score[l] = Σ_p w_p [l_p = l]`` with
  ``w_p`` = reliability (else ``default_reliability``), confidence = the winner's share
  of the weight.
* **Share** (rule ``"share"``, seed 001's plain rule, for reproducing its experiment):
  the most common attribute, confidence = its share of the counted matches.

Acceptance (:func:`decide`): ``"weighted"`` (the default) needs at least
``min_matches`` *distinct players* and a posterior (or vote confidence) of the winner
``>= accept_confidence``; ``"share"`` needs ``min_matches`` matches and a share ``>=
accept_confidence`` (exactly as :func:`crowdplatform.quality.majority.acceptance`). A tie
for first place is never accepted. The :class:`LabelDecision` records the rule, the
players, their weights and the posterior, so an accepted label can show why.

Weights in the evidence: for the posterior rule, the log-likelihood ratio a player's
answer adds for their label against the strongest alternative,
``log π_p[l, l] - max_{k≠l} log π_p[k, l]`` (0 for an uninformative player); for the
vote, the vote weight; for the share rule, the player's number of matches.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal, TypeVar

import numpy as np
import numpy.typing as npt

from crowdplatform.quality.majority import Threshold, acceptance, as_fraction, majority

__all__ = [
    "Evidence",
    "LabelDecision",
    "PlayerSkill",
    "decide",
    "dedupe_matches",
    "label_posterior",
]

P = TypeVar("P", bound=Hashable)
FloatArray = npt.NDArray[np.float64]

#: Probabilities of a player's matrix are clipped to ``[EPS, 1 - EPS]``.
EPS: float = 1e-6

Rule = Literal["posterior", "vote", "share"]


@dataclass(frozen=True)
class PlayerSkill:
    """What is known about a player's skill.

    Attributes
    ----------
    confusion : array_like of shape (K, K), optional
        ``confusion[k][l]`` = P(answers class ``l`` | true class ``k``), the classes in
        the order of :func:`label_posterior`'s ``classes``; rows are normalised.
    reliability : float, optional
        Probability of a right answer (e.g. from honeypots), in [0, 1].
    answers : int, default 0
        Answers behind ``confusion`` (it is used from ``min_skill_answers`` on).
    """

    confusion: Sequence[Sequence[float]] | FloatArray | None = None
    reliability: float | None = None
    answers: int = 0


@dataclass(frozen=True)
class Evidence:
    """One counted player: their label and the weight their answer got."""

    player: Hashable
    label: Hashable
    weight: float
    matches: int = 1


@dataclass(frozen=True)
class LabelDecision:
    """A request's label, its confidence and whether it is accepted, with the evidence.

    Attributes
    ----------
    rule : {"posterior", "vote", "share"}
        How ``posterior`` was computed.
    acceptance : {"weighted", "share"}
        Which acceptance rule was applied.
    label : hashable or None
        The winner (``None`` without matches).
    confidence : float
        The winner's posterior probability (vote: weight share; share: match share).
    posterior : dict
        Probability (or share) per class.
    accepted : bool
    reason : str
        ``accepted``, ``no_matches``, ``too_few_players`` (or ``too_few_matches``),
        ``tie`` or ``below_confidence``.
    players : int
        Distinct players counted.
    matches : int
        Matches counted (after :func:`dedupe_matches`).
    evidence : tuple of Evidence
        One entry per counted player, in order of first match.
    """

    rule: Rule
    acceptance: Literal["weighted", "share"]
    label: Hashable | None
    confidence: float
    posterior: dict[Hashable, float]
    accepted: bool
    reason: str
    players: int
    matches: int
    evidence: tuple[Evidence, ...] = field(default=())


def dedupe_matches(
    matches: Iterable[tuple[P, Hashable]], *, per_player: int | None = 1
) -> list[tuple[P, Hashable]]:
    """Keep at most ``per_player`` matches of each player (the first ones).

    Parameters
    ----------
    matches : iterable of (player, label)
        The matches of one request, in the order they were made.
    per_player : int or None, default 1
        Matches counted per player; ``None`` counts all (seed 001's behaviour).

    Returns
    -------
    list of (player, label)
        The counted matches, in their original order.
    """
    if per_player is None:
        return list(matches)
    if isinstance(per_player, bool) or not isinstance(per_player, int) or per_player < 1:
        raise ValueError(f"per_player must be an integer >= 1 or None, got {per_player!r}")
    used: Counter[P] = Counter()
    out: list[tuple[P, Hashable]] = []
    for player, label in matches:
        if used[player] < per_player:
            used[player] += 1
            out.append((player, label))
    return out


def _one_coin(reliability: float, n_k: int) -> FloatArray:
    r = min(max(float(reliability), 0.0), 1.0)
    off = (1.0 - r) / (n_k - 1) if n_k > 1 else 0.0
    matrix = np.full((n_k, n_k), off)
    np.fill_diagonal(matrix, r)
    return matrix


def _matrix(
    skill: PlayerSkill | None, n_k: int, min_skill_answers: int, default: float
) -> tuple[FloatArray, bool]:
    """The player's confusion matrix and whether it carries skill information."""
    if skill is not None and skill.confusion is not None and skill.answers >= min_skill_answers:
        m = np.asarray(skill.confusion, dtype=np.float64)
        if m.shape != (n_k, n_k) or not np.isfinite(m).all() or (m < 0).any():
            raise ValueError(f"a confusion matrix must be finite, >= 0, of shape ({n_k}, {n_k})")
        sums = m.sum(axis=1, keepdims=True)
        m = np.where(sums > 0, m / np.where(sums > 0, sums, 1.0), 1.0 / n_k)
        return m, True
    if skill is not None and skill.reliability is not None:
        return _one_coin(skill.reliability, n_k), True
    return _one_coin(default, n_k), False


def label_posterior(
    matches: Sequence[tuple[P, Hashable]],
    classes: Sequence[Hashable],
    skills: Mapping[P, PlayerSkill] | None = None,
    *,
    prior: Sequence[float] | FloatArray | None = None,
    min_skill_answers: int = 10,
    default_reliability: float | None = None,
) -> tuple[FloatArray, list[float]]:
    """Skill-weighted posterior over ``classes`` from (already deduped) matches.

    Parameters
    ----------
    matches : sequence of (player, label)
        Each label must be one of ``classes``.
    classes : sequence
        The attribute group's classes (the axes of the confusion matrices).
    skills : mapping player -> PlayerSkill, optional
    prior : sequence of float, optional
        Class prior (default uniform).
    min_skill_answers : int, default 10
        Answers a confusion matrix needs to be used (else the reliability is).
    default_reliability : float, optional
        Reliability of a player without any skill information; default ``1/K``
        (uninformative).

    Returns
    -------
    posterior : ndarray of shape (K,)
    weights : list of float
        Per match, the log-likelihood ratio it adds for its label (module doc).
    """
    n_k = len(classes)
    if n_k < 1:
        raise ValueError("classes must not be empty")
    index = {c: k for k, c in enumerate(classes)}
    default = 1.0 / n_k if default_reliability is None else float(default_reliability)
    base = np.full(n_k, 1.0 / n_k) if prior is None else np.asarray(prior, dtype=np.float64)
    if base.shape != (n_k,) or (base < 0).any() or not base.sum() > 0:
        raise ValueError(f"prior must be {n_k} non-negative numbers, not all 0")
    log_post = np.log(np.clip(base / base.sum(), EPS, None))
    weights: list[float] = []
    skills = skills or {}
    for player, label in matches:
        if label not in index:
            raise ValueError(f"label {label!r} is not one of the classes")
        matrix, _ = _matrix(skills.get(player), n_k, min_skill_answers, default)
        column = np.log(np.clip(matrix[:, index[label]], EPS, 1.0 - EPS))
        log_post += column
        own = column[index[label]]
        others = np.delete(column, index[label])
        weights.append(float(own - others.max()) if others.size else 0.0)
    log_post -= log_post.max()
    post = np.exp(log_post)
    out: FloatArray = post / post.sum()
    return out, weights


def _winner(scores: Mapping[Hashable, float], classes: Sequence[Hashable]) -> tuple[Hashable, bool]:
    """Best class (ties: first in ``classes``) and whether it is tied."""
    best = max(scores.values())
    leaders = [c for c in classes if scores.get(c, 0.0) == best]
    return leaders[0], len(leaders) > 1


def decide(
    matches: Iterable[tuple[P, Hashable]],
    classes: Sequence[Hashable],
    skills: Mapping[P, PlayerSkill] | None = None,
    *,
    aggregation: Literal["weighted", "share"] = "weighted",
    min_matches: int = 3,
    accept_confidence: Threshold = 0.95,
    per_player: int | None = 1,
    min_skilled: int = 1,
    min_skill_answers: int = 10,
    default_reliability: float | None = None,
    prior: Sequence[float] | FloatArray | None = None,
) -> LabelDecision:
    """Label, confidence and acceptance of one request.

    Parameters
    ----------
    matches : iterable of (player, label)
        The request's matches in the order they were made.
    classes : sequence
        The attribute group's classes.
    skills : mapping player -> PlayerSkill, optional
    aggregation : {"weighted", "share"}, default "weighted"
        Acceptance rule (module doc); ``"share"`` is seed 001's (pass
        ``per_player=None`` as well to count every match, as the paper does).
    min_matches : int, default 3
        Distinct players (weighted) or matches (share) needed, ``>= 0``.
    accept_confidence : float, Fraction, Decimal or int, default 0.95
        Lowest confidence of the winner, in [0, 1], inclusive.
    per_player : int or None, default 1
        Matches per player that count (:func:`dedupe_matches`).
    min_skilled : int, default 1
        Players with skill information needed for the posterior rule; below that the
        reliability-weighted vote is used.
    min_skill_answers, default_reliability, prior
        As for :func:`label_posterior`.

    Returns
    -------
    LabelDecision
    """
    if isinstance(min_matches, bool) or not isinstance(min_matches, int) or min_matches < 0:
        raise ValueError(f"min_matches must be an integer >= 0, got {min_matches!r}")
    theta = as_fraction(accept_confidence)
    if not 0 <= theta <= 1:
        raise ValueError(f"accept_confidence must be in [0, 1], got {accept_confidence!r}")
    if aggregation not in ("weighted", "share"):
        raise ValueError(f"aggregation must be 'weighted' or 'share', got {aggregation!r}")
    counted = dedupe_matches(matches, per_player=per_player)
    skills = skills or {}
    per_player_label: dict[P, Hashable] = {}
    per_player_count: Counter[P] = Counter()
    for player, label in counted:
        per_player_label.setdefault(player, label)
        per_player_count[player] += 1
    n_players = len(per_player_label)
    empty = dict.fromkeys(classes, 0.0)

    if aggregation == "share":
        counts = Counter(str(label) for _, label in counted)
        by_name = {str(c): c for c in classes}
        share = {c: counts.get(str(c), 0) / len(counted) if counted else 0.0 for c in classes}
        evidence = tuple(
            Evidence(p, per_player_label[p], float(per_player_count[p]), per_player_count[p])
            for p in per_player_label
        )
        if not counted:
            return LabelDecision("share", "share", None, 0.0, empty, False, "no_matches", 0, 0)
        result = majority(counts)  # ties: the lexicographically smallest name
        label = by_name.get(str(result.winner), result.winner)
        ok = acceptance(dict(counts), min_matches, theta)
        if ok:
            reason = "accepted"
        elif len(counted) < min_matches:
            reason = "too_few_matches"
        elif _winner(share, classes)[1]:
            reason = "tie"
        else:
            reason = "below_confidence"
        return LabelDecision(
            "share",
            "share",
            label,
            result.confidence,
            share,
            ok,
            reason,
            n_players,
            len(counted),
            evidence,
        )

    if not counted:
        return LabelDecision("posterior", "weighted", None, 0.0, empty, False, "no_matches", 0, 0)
    n_k = len(classes)
    default = 1.0 / n_k if default_reliability is None else float(default_reliability)
    skilled = sum(
        _matrix(skills.get(p), n_k, min_skill_answers, default)[1] for p in per_player_label
    )
    rule: Rule
    if skilled >= min_skilled:
        rule = "posterior"
        post, weights = label_posterior(
            counted,
            classes,
            skills,
            prior=prior,
            min_skill_answers=min_skill_answers,
            default_reliability=default_reliability,
        )
        scores = {c: float(post[k]) for k, c in enumerate(classes)}
        player_weight: dict[P, float] = {}
        for (player, _), w in zip(counted, weights, strict=True):
            player_weight[player] = player_weight.get(player, 0.0) + w
    else:
        rule = "vote"
        totals = dict.fromkeys(classes, 0.0)
        player_weight = {}
        for player, label in counted:
            skill = skills.get(player)
            w = (
                skill.reliability
                if skill is not None and skill.reliability is not None
                else default
            )
            if label not in totals:
                raise ValueError(f"label {label!r} is not one of the classes")
            totals[label] += w
            player_weight[player] = player_weight.get(player, 0.0) + w
        weight_sum = sum(totals.values())
        scores = {c: (v / weight_sum if weight_sum > 0 else 0.0) for c, v in totals.items()}
    evidence = tuple(
        Evidence(p, per_player_label[p], player_weight[p], per_player_count[p])
        for p in per_player_label
    )
    label, tied = _winner(scores, classes)
    confidence = scores[label]
    if n_players < min_matches:
        ok, reason = False, "too_few_players"
    elif tied:
        ok, reason = False, "tie"
    elif not math.isfinite(confidence) or confidence < float(theta):
        ok, reason = False, "below_confidence"
    else:
        ok, reason = True, "accepted"
    return LabelDecision(
        rule, "weighted", label, confidence, scores, ok, reason, n_players, len(counted), evidence
    )
