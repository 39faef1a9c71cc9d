"""Rings: accounts that agree with each other and with nobody else.

A colluding ring (or one person behind several accounts) gives the same answer on the
tasks it attacks, whatever the truth. Each member may look fine alone -- honest on the
other tasks, so their overall agreement with the consensus stays high -- but on the
tasks two members share they agree with each other far more than either agrees with
the consensus (the aggregate of everyone, e.g. Dawid–Skene labels).

For every pair of workers ``u, v`` with at least ``min_common`` tasks in common:

* ``agreement`` = share of the common tasks on which ``u`` and ``v`` gave the same
  answer;
* ``consensus_u``, ``consensus_v`` = share of the same common tasks on which each agreed
  with the consensus;
* ``excess = agreement - max(consensus_u, consensus_v)``;
* ``joint_deviations`` = common tasks on which both gave the same answer *and* it is
  not the consensus.

Two independent workers agree with each other *less* than the better one agrees with
the consensus (both must be right, or wrong the same way), so honest pairs have
``excess <= 0`` up to noise, and they rarely deviate together (for two 90 % workers and
four classes, about 0.3 % of their common tasks). On a handful of common tasks the
shares are noisy, so a pair is linked only when ``agreement >= min_agreement``,
``excess >= min_excess`` *and* ``joint_deviations >= min_joint`` (default 3); a ring is a connected group of linked workers
(:func:`find_rings`), reported with its links and the tasks where at least two members
answered -- the tasks to re-open for extra answers. The verdict is for a requester's
review, not an automatic block: friends who do the same tasks together and both get
them wrong look the same.

All counts are sparse products (workers × tasks incidence matrices), so the cost grows
with the pairs that share tasks, not with all pairs of workers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

__all__ = ["PairAgreement", "Ring", "find_rings", "pair_agreements"]

IntArray = npt.NDArray[np.intp]
FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class PairAgreement:
    """Agreement statistics of two workers on the tasks they share (module doc)."""

    u: int
    v: int
    common: int
    agreement: float
    consensus_u: float
    consensus_v: float
    joint_deviations: int = 0

    @property
    def excess(self) -> float:
        """``agreement - max(consensus_u, consensus_v)``."""
        return self.agreement - max(self.consensus_u, self.consensus_v)


@dataclass(frozen=True)
class Ring:
    """A connected group of linked workers.

    Attributes
    ----------
    members : tuple of int
        Worker indices, ascending.
    links : tuple of PairAgreement
        The linked pairs inside the group.
    items : tuple of int
        Tasks answered by at least two members (to re-open for extra answers).
    """

    members: tuple[int, ...]
    links: tuple[PairAgreement, ...]
    items: tuple[int, ...]


def _check(answers: npt.ArrayLike, consensus: npt.ArrayLike) -> tuple[IntArray, IntArray, int, int]:
    arr = np.asarray(answers)
    if arr.ndim != 2 or arr.shape[1] != 3 or not np.issubdtype(arr.dtype, np.integer):
        raise ValueError("answers must be integer (item, worker, label) rows")
    if arr.shape[0] and (arr < 0).any():
        raise ValueError("indices must be >= 0")
    cons = np.asarray(consensus)
    if cons.ndim != 1 or not np.issubdtype(cons.dtype, np.integer):
        raise ValueError("consensus must be a 1-D integer array (-1: none)")
    n_items = max(int(arr[:, 0].max()) + 1 if arr.shape[0] else 0, cons.shape[0])
    if arr.shape[0] and int(arr[:, 0].max()) >= cons.shape[0]:
        raise ValueError("consensus must have an entry for every item")
    n_workers = int(arr[:, 1].max()) + 1 if arr.shape[0] else 0
    # one answer per (worker, item): the first
    key = arr[:, 1].astype(np.int64) * max(n_items, 1) + arr[:, 0]
    _, first = np.unique(key, return_index=True)
    rows = arr[np.sort(first)].astype(np.intp)
    return rows, cons.astype(np.intp), n_items, n_workers


def _pair_counts(
    rows: IntArray, consensus: IntArray, n_items: int, n_workers: int
) -> tuple[Any, Any, Any, Any]:
    """Sparse (workers × workers) common, same-answer and consensus-agreement counts."""
    items, workers, labels = rows[:, 0], rows[:, 1], rows[:, 2]
    n_labels = int(labels.max()) + 1 if labels.size else 1
    ones = np.ones(items.size)
    presence = sp.csr_matrix((ones, (workers, items)), shape=(n_workers, n_items))
    one_hot = sp.csr_matrix(
        (ones, (workers, items * n_labels + labels)), shape=(n_workers, n_items * n_labels)
    )
    right = (consensus[items] == labels) & (consensus[items] >= 0)
    agrees = sp.csr_matrix((right.astype(np.float64), (workers, items)), shape=(n_workers, n_items))
    common = (presence @ presence.T).tocoo()
    same = (one_hot @ one_hot.T).tocsr()
    with_consensus = (agrees @ presence.T).tocsr()  # [u, v]: u right on tasks v shares
    both_right = (agrees @ agrees.T).tocsr()
    return common, same, with_consensus, both_right


def pair_agreements(
    answers: npt.ArrayLike, consensus: npt.ArrayLike, *, min_common: int = 5
) -> list[PairAgreement]:
    """Agreement statistics of every pair of workers sharing ``min_common`` tasks.

    Parameters
    ----------
    answers : array_like of int, shape (n_answers, 3)
        ``(item, worker, label)`` rows (see
        :func:`crowdplatform.quality.dawid_skene.encode_answers`); a worker's repeated
        answer to one item counts once (the first).
    consensus : array_like of int, shape (n_items,)
        The consensus label per item (e.g. ``DawidSkene().fit(...).labels_``), ``-1``
        for none.
    min_common : int, default 5
        Shared tasks needed before a pair is judged.

    Returns
    -------
    list of PairAgreement
        Pairs ``u < v``.
    """
    if isinstance(min_common, bool) or not isinstance(min_common, int) or min_common < 1:
        raise ValueError(f"min_common must be an integer >= 1, got {min_common!r}")
    rows, cons, n_items, n_workers = _check(answers, consensus)
    if rows.shape[0] == 0:
        return []
    common, same, with_consensus, both_right = _pair_counts(rows, cons, n_items, n_workers)
    keep = (common.row < common.col) & (common.data >= min_common)
    u, v, n = common.row[keep], common.col[keep], common.data[keep]
    n_same = np.asarray(same[u, v]).ravel()
    joint = n_same - np.asarray(both_right[u, v]).ravel()
    cu = np.asarray(with_consensus[u, v]).ravel() / n
    cv = np.asarray(with_consensus[v, u]).ravel() / n
    return [
        PairAgreement(int(a), int(b), int(c), float(g / c), float(x), float(y), int(round(j)))
        for a, b, c, g, x, y, j in zip(u, v, n, n_same, cu, cv, joint, strict=True)
    ]


def find_rings(
    answers: npt.ArrayLike,
    consensus: npt.ArrayLike,
    *,
    min_common: int = 5,
    min_agreement: float = 0.8,
    min_excess: float = 0.2,
    min_joint: int = 3,
    min_size: int = 2,
) -> list[Ring]:
    """Groups of workers who agree with each other and not with the consensus.

    Parameters
    ----------
    answers, consensus, min_common
        As for :func:`pair_agreements`.
    min_agreement : float, default 0.8
        Lowest agreement of a linked pair on their common tasks.
    min_excess : float, default 0.2
        Lowest ``agreement - max(consensus_u, consensus_v)`` of a linked pair.
    min_joint : int, default 3
        Fewest common tasks on which a linked pair gave the same non-consensus answer.
    min_size : int, default 2
        Smallest group reported.

    Returns
    -------
    list of Ring
        Largest first (ties: lowest member first).
    """
    rows, cons, n_items, n_workers = _check(answers, consensus)
    links = [
        p
        for p in pair_agreements(rows, cons, min_common=min_common)
        if p.agreement >= min_agreement
        and p.excess >= min_excess
        and p.joint_deviations >= min_joint
    ]
    if not links:
        return []
    u = np.array([p.u for p in links], dtype=np.intp)
    v = np.array([p.v for p in links], dtype=np.intp)
    graph = sp.coo_matrix((np.ones(u.size), (u, v)), shape=(n_workers, n_workers))
    _, component = connected_components(graph, directed=False)
    linked = np.unique(np.concatenate([u, v]))
    rings: list[Ring] = []
    for c in np.unique(component[linked]):
        members = linked[component[linked] == c]
        if members.size < min_size:
            continue
        member_set = set(members.tolist())
        in_ring = np.isin(rows[:, 1], members)
        per_item = np.bincount(rows[in_ring, 0], minlength=n_items)
        rings.append(
            Ring(
                members=tuple(int(m) for m in members),
                links=tuple(p for p in links if p.u in member_set),
                items=tuple(int(i) for i in np.flatnonzero(per_item >= 2)),
            )
        )
    rings.sort(key=lambda r: (-len(r.members), r.members))
    return rings
