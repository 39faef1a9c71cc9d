"""Grouping consensus (seed 002 §III-C): many workers' bins → object clusters.

A grouping HIT shows up to 20 masked crops; the worker sorts them into bins. Every pair
of crops in one bin is a *positive* link, every pair in different bins a *negative*
link. Links from all answers form a sparse signed graph over all crops: pair ``(i, j)``
has ``P_ij`` (weighted) positive and ``N_ij`` negative votes; pairs no worker saw together
have none.

Clustering: correlation clustering
----------------------------------
We look for the partition with the fewest disagreements with the votes,

.. math:: D = \\sum_{i<j \\text{ together}} N_{ij} + \\sum_{i<j \\text{ apart}} P_{ij},

which is exactly what the answers say, with no number of clusters to choose and no
opinion on pairs nobody compared (they cost nothing either way). Minimising ``D`` is
NP-hard; we use

1. **pivot** (KwikCluster, Ailon, Charikar & Newman 2008): visit crops in a seeded random
   order; an unclustered crop starts a cluster and takes every unclustered neighbour whose
   net vote ``P_ij - N_ij`` is positive (a 3-approximation in expectation on complete
   graphs), then
2. **local moves**: move a crop to the neighbouring cluster (or a new singleton) that
   lowers ``D`` the most -- its gain is the sum of net votes to the members of the new
   cluster minus those to its current one -- until no single move helps. Every sweep
   scores all crops against all clusters with one sparse product; only crops that can
   gain are then moved one by one (re-scored first, so ``D`` never rises).

3. **merges**, alternating with local moves while they lower ``D``: two clusters with a
   positive net vote between them merge (greedy additive edge contraction, Keuper et
   al. 2015, in parallel rounds of mutual best pairs).

Pivot alone lets one wrong link of a pivot misplace a crop; local moves repair that with
all the crop's links. On 20-crop trays most pairs are never compared, so a pivot's
direct neighbours are only a part of its object: pivot + local moves then leaves each
object split into several clusters that no single-crop move can join (on 1,000 crops of
10 planted objects it stopped at 1.5 times the planted clustering's disagreement; with the
merges it ends below it). The best of ``n_init`` seeded runs is kept. Agglomerative
clustering on signed affinities was the alternative: it needs a linkage and a stopping
threshold, and averages over pairs nobody compared (which the sparse 20-crop HITs leave
for most pairs), so its answer depends on choices the votes do not make.

After clustering, clusters with fewer than ``min_size`` members (default 5, seed 002)
are dropped: their crops get label ``-1``. Each answer's agreement with the clustering is
the adjusted Rand index (Hubert & Arabie 1985) on the crops it sorted, against the
clustering before small clusters are dropped (dropping is about usefulness, not about
who was right).
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import sparse

__all__ = [
    "PartitionConsensus",
    "adjusted_rand_index",
    "disagreement",
    "partition_ari",
    "signed_graph",
    "trivial_partition",
    "worker_ari",
]

IntArray = npt.NDArray[np.intp]
FloatArray = npt.NDArray[np.float64]

Partition = Sequence[Sequence[Hashable]]


def _comb2(x: npt.NDArray[Any]) -> float:
    v = np.asarray(x, dtype=np.float64)
    return float((v * (v - 1) / 2).sum())


def adjusted_rand_index(labels_true: npt.ArrayLike, labels_pred: npt.ArrayLike) -> float:
    """Adjusted Rand index of two labelings of the same items (Hubert & Arabie 1985).

    .. math:: ARI = \\frac{\\sum_{ij} \\binom{n_{ij}}{2} - E}{\\frac12 (\\sum_i
              \\binom{a_i}{2} + \\sum_j \\binom{b_j}{2}) - E}, \\quad
              E = \\frac{\\sum_i \\binom{a_i}{2} \\sum_j \\binom{b_j}{2}}{\\binom{n}{2}}

    from the contingency table ``n_ij`` with row sums ``a_i`` and column sums ``b_j``.
    When the denominator is 0 (both labelings put everything together, or both keep
    everything apart, or fewer than 2 items) the labelings agree and the result is 1.0,
    as in scikit-learn.

    Parameters
    ----------
    labels_true, labels_pred : array-like, shape (n,)
        Any hashable labels.

    Returns
    -------
    float
        1.0 for identical partitions, about 0 for independent ones, can be negative.
    """
    a = np.asarray(labels_true)
    b = np.asarray(labels_pred)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"labelings must be 1-D and equally long, got {a.shape} and {b.shape}")
    n = a.size
    if n < 2:
        return 1.0
    _, ai = np.unique(a, return_inverse=True)
    _, bi = np.unique(b, return_inverse=True)
    table = sparse.coo_matrix(
        (np.ones(n), (ai.ravel(), bi.ravel())), shape=(ai.max() + 1, bi.max() + 1)
    ).tocsr()
    index = _comb2(table.data)
    sum_a = _comb2(np.bincount(ai.ravel()))
    sum_b = _comb2(np.bincount(bi.ravel()))
    expected = sum_a * sum_b / (n * (n - 1) / 2)
    maximum = (sum_a + sum_b) / 2
    if maximum == expected:
        return 1.0
    return float((index - expected) / (maximum - expected))


def _check_partition(partition: Partition, where: int) -> list[list[Hashable]]:
    bins = [list(b) for b in partition]
    seen: set[Hashable] = set()
    for b in bins:
        for item in b:
            if item in seen:
                raise ValueError(f"partition {where} puts item {item!r} in more than one place")
            seen.add(item)
    return bins


def _encode(
    partitions: Sequence[Partition],
) -> tuple[list[Hashable], list[tuple[IntArray, IntArray]]]:
    items: list[Hashable] = []
    index: dict[Hashable, int] = {}
    encoded: list[tuple[IntArray, IntArray]] = []
    for p, partition in enumerate(partitions):
        bins = _check_partition(partition, p)
        ids: list[int] = []
        labels: list[int] = []
        for b, members in enumerate(bins):
            for item in members:
                if item not in index:
                    index[item] = len(items)
                    items.append(item)
                ids.append(index[item])
                labels.append(b)
        encoded.append((np.array(ids, dtype=np.intp), np.array(labels, dtype=np.intp)))
    return items, encoded


def signed_graph(
    partitions: Sequence[Partition],
    sample_weight: npt.ArrayLike | None = None,
) -> tuple[list[Hashable], sparse.csr_matrix, sparse.csr_matrix]:
    """Positive and negative link counts from several partitions.

    Parameters
    ----------
    partitions : sequence of partitions
        Each a sequence of bins, each bin a sequence of hashable item ids. Answers may
        cover different items.
    sample_weight : array-like, shape (n_partitions,), optional
        Weight of each answer's links (e.g. its worker's skill); default 1.

    Returns
    -------
    items : list
        Item ids in order of first appearance; row/column order of the matrices.
    positive, negative : scipy.sparse.csr_matrix of float64, shape (n_items, n_items)
        Symmetric, zero diagonal: weighted votes for "same object" / "different objects".
    """
    items, encoded = _encode(partitions)
    weights = _weights(sample_weight, len(encoded))
    n = len(items)
    # Vectorised per answer size: answers of equal size share one triu index pattern.
    rows: list[IntArray] = []
    cols: list[IntArray] = []
    vals: list[FloatArray] = []
    signs: list[npt.NDArray[np.bool_]] = []
    sizes = np.array([len(ids) for ids, _ in encoded], dtype=np.intp)
    for size in np.unique(sizes):
        if size < 2:
            continue
        chosen = np.flatnonzero(sizes == size)
        ids = np.stack([encoded[c][0] for c in chosen])
        labels = np.stack([encoded[c][1] for c in chosen])
        ti, tj = np.triu_indices(int(size), k=1)
        rows.append(ids[:, ti].ravel())
        cols.append(ids[:, tj].ravel())
        signs.append((labels[:, ti] == labels[:, tj]).ravel())
        vals.append(np.repeat(weights[chosen], len(ti)))
    if rows:
        r, c = np.concatenate(rows), np.concatenate(cols)
        v, same = np.concatenate(vals), np.concatenate(signs)
    else:
        r = c = np.zeros(0, dtype=np.intp)
        v = np.zeros(0)
        same = np.zeros(0, dtype=bool)

    def build(mask: npt.NDArray[np.bool_]) -> sparse.csr_matrix:
        m = sparse.coo_matrix((v[mask], (r[mask], c[mask])), shape=(n, n)).tocsr()
        return (m + m.T).tocsr()

    return items, build(same), build(~same)


def _weights(sample_weight: npt.ArrayLike | None, n: int) -> FloatArray:
    if sample_weight is None:
        return np.ones(n)
    w = np.asarray(sample_weight, dtype=np.float64).reshape(-1)
    if w.shape != (n,):
        raise ValueError(f"sample_weight needs {n} values, got {w.shape}")
    if (w < 0).any() or not np.isfinite(w).all():
        raise ValueError("sample_weight must be finite and non-negative")
    return w


def disagreement(
    labels: npt.ArrayLike, positive: sparse.spmatrix, negative: sparse.spmatrix
) -> float:
    """Correlation-clustering cost: negative votes inside clusters + positive votes across.

    Parameters
    ----------
    labels : array-like of int, shape (n_items,)
    positive, negative : sparse matrices, shape (n_items, n_items), symmetric

    Returns
    -------
    float
        Each unordered pair counted once.
    """
    lab = np.asarray(labels)
    total = 0.0
    for matrix, inside in ((negative, True), (positive, False)):
        coo = sparse.triu(matrix, k=1).tocoo()
        same = lab[coo.row] == lab[coo.col]
        total += float(coo.data[same if inside else ~same].sum())
    return total


def _pivot(net: sparse.csr_matrix, rng: np.random.Generator) -> IntArray:
    n = net.shape[0]
    labels = np.full(n, -1, dtype=np.intp)
    indptr, indices, data = net.indptr, net.indices, net.data
    next_label = 0
    for v in rng.permutation(n):
        if labels[v] >= 0:
            continue
        nbrs = indices[indptr[v] : indptr[v + 1]]
        vals = data[indptr[v] : indptr[v + 1]]
        take = nbrs[(vals > 0) & (labels[nbrs] < 0)]
        labels[v] = next_label
        labels[take] = next_label
        next_label += 1
    return labels


def _local_moves(net: sparse.csr_matrix, labels: IntArray, max_sweeps: int) -> IntArray:
    n = net.shape[0]
    labels = labels.copy()
    indptr, indices, data = net.indptr, net.indices, net.data
    eps = 1e-9
    for _ in range(max_sweeps):
        k = int(labels.max()) + 1 if n else 0
        member = sparse.csr_matrix((np.ones(n), (np.arange(n), labels)), shape=(n, k))
        score = (net @ member).tocoo()  # score[v, c] = sum of net votes of v to cluster c
        own = np.zeros(n)
        is_own = score.col == labels[score.row]
        np.add.at(own, score.row[is_own], score.data[is_own])
        best_other = np.zeros(n)  # a new singleton scores 0
        np.maximum.at(best_other, score.row[~is_own], score.data[~is_own])
        candidates = np.flatnonzero(best_other - own > eps)
        if candidates.size == 0:
            break
        sizes = np.bincount(labels, minlength=k).astype(np.intp)
        free = list(np.flatnonzero(sizes == 0))
        moved = 0
        for v in candidates:
            nbrs = indices[indptr[v] : indptr[v + 1]]
            vals = data[indptr[v] : indptr[v + 1]]
            lab = labels[nbrs]
            uniq, inv = np.unique(lab, return_inverse=True)
            sums = np.bincount(inv, weights=vals)
            cur = labels[v]
            here = uniq == cur
            own_v = float(sums[here].sum())
            others = sums[~here]
            if others.size and others.max() > 0:
                target = int(uniq[~here][int(np.argmax(others))])
                gain = float(others.max()) - own_v
            else:
                target = -1  # a new singleton
                gain = -own_v if sizes[cur] > 1 else 0.0
            if gain <= eps:
                continue
            if target < 0:
                if free:
                    target = int(free.pop())
                else:
                    target = int(sizes.size)
                    sizes = np.append(sizes, 0)
            sizes[cur] -= 1
            sizes[target] += 1
            if sizes[cur] == 0:
                free.append(cur)
            labels[v] = target
            moved += 1
        if moved == 0:
            break
        _, labels = np.unique(labels, return_inverse=True)
        labels = labels.astype(np.intp)
    return labels


def _merge_clusters(net: sparse.csr_matrix, labels: IntArray) -> IntArray:
    """Merge clusters while two have positive net votes between them.

    Greedy additive edge contraction (Keuper et al. 2015) on the cluster graph, done in
    parallel rounds: every cluster picks the neighbour it has the largest positive net
    vote with, mutual picks merge. The best pair overall is always mutual, so each round
    merges at least once; every merge lowers the disagreement by exactly that vote.
    """
    n = net.shape[0]
    labels = labels.copy()
    while n:
        k = int(labels.max()) + 1
        member = sparse.csr_matrix((np.ones(n), (np.arange(n), labels)), shape=(n, k))
        between = (member.T @ net @ member).tocoo()
        keep = (between.row != between.col) & (between.data > 1e-9)
        rows, cols, vals = between.row[keep], between.col[keep], between.data[keep]
        if rows.size == 0:
            break
        order = np.lexsort((cols, -vals, rows))  # per row: largest vote first, ties low col
        rows, cols = rows[order], cols[order]
        first = np.ones(rows.size, dtype=bool)
        first[1:] = rows[1:] != rows[:-1]
        best = np.full(k, -1, dtype=np.intp)
        best[rows[first]] = cols[first]
        c = np.flatnonzero(best >= 0)
        mutual = c[(best[best[c]] == c) & (c < best[c])]
        target = np.arange(k)
        target[best[mutual]] = mutual
        _, labels = np.unique(target[labels], return_inverse=True)
        labels = labels.astype(np.intp)
    return labels


def partition_ari(partition: Partition, reference: Partition) -> float:
    """ARI of two partitions on the items both contain (e.g. an answer vs gold).

    Parameters
    ----------
    partition, reference : sequence of bins of hashable item ids

    Returns
    -------
    float
        1.0 when fewer than two items are shared.
    """
    a = {item: b for b, members in enumerate(_check_partition(partition, 0)) for item in members}
    r = {item: b for b, members in enumerate(_check_partition(reference, 1)) for item in members}
    shared = [item for item in a if item in r]
    return adjusted_rand_index([a[i] for i in shared], [r[i] for i in shared])


def worker_ari(
    partition_ari: npt.ArrayLike, workers: Sequence[Hashable], *, sizes: npt.ArrayLike | None = None
) -> dict[Hashable, float]:
    """Each worker's agreement with the clustering: the mean ARI of their answers.

    Parameters
    ----------
    partition_ari : array-like, shape (n_partitions,)
        ``PartitionConsensus.partition_ari_``.
    workers : sequence, length n_partitions
        Who gave each answer.
    sizes : array-like, shape (n_partitions,), optional
        Weights for the mean (e.g. crops per answer); default equal.

    Returns
    -------
    dict worker -> float
        In order of first appearance.
    """
    scores = np.asarray(partition_ari, dtype=np.float64).reshape(-1)
    if len(workers) != scores.size:
        raise ValueError(f"{scores.size} scores but {len(workers)} workers")
    weights = np.ones(scores.size) if sizes is None else np.asarray(sizes, dtype=np.float64)
    order: dict[Hashable, int] = {}
    codes = np.array([order.setdefault(w, len(order)) for w in workers], dtype=np.intp)
    total = np.bincount(codes, weights=weights * scores, minlength=len(order))
    count = np.bincount(codes, weights=weights, minlength=len(order))
    return {w: float(total[i] / count[i]) if count[i] else 0.0 for w, i in order.items()}


def trivial_partition(partition: Partition, gold: Partition) -> str | None:
    """Why a grouping answer is trivial work by the gold, or ``None`` when it is not.

    Trivial (seed 002 §II-C, "blank or trivial work"): every crop (at least 2) in one
    bin while the gold shows more than one object among them, or every crop in a bin of
    its own while the gold puts some of them together. Without gold neither is wrong in
    itself (a tray may hold one object only), so the caller needs a gold partition.

    Parameters
    ----------
    partition : sequence of bins
        The answer.
    gold : sequence of bins
        Reference partition covering (some of) the same crops.

    Returns
    -------
    str or None
        A reason the worker can read.
    """
    bins = [b for b in _check_partition(partition, 0) if len(b)]
    n = sum(len(b) for b in bins)
    if n < 2:
        return None
    gold_of = {i: g for g, members in enumerate(_check_partition(gold, 1)) for i in members}
    seen = [gold_of[i] for b in bins for i in b if i in gold_of]
    if len(bins) == 1 and len(set(seen)) > 1:
        return "all crops were put into one bin, but they show different objects"
    if len(bins) == n and len(seen) > len(set(seen)):
        return "every crop was put into a bin of its own, but some show the same object"
    return None


class PartitionConsensus:
    """Correlation clustering of several workers' partitions (see the module notes).

    Parameters
    ----------
    min_size : int, default 5
        Clusters with fewer members are dropped (label -1), as in seed 002.
    n_init : int, default 4
        Seeded pivot + local-move runs; the one with the fewest disagreements is kept.
    max_sweeps : int, default 50
        Limit on local-move sweeps per run.
    max_rounds : int, default 20
        Limit on merge + local-move rounds after the first local moves.
    random_state : int, numpy Generator or None, default None

    Attributes
    ----------
    items_ : list
        Item ids in order of first appearance.
    raw_labels_ : ndarray of int, shape (n_items,)
        Cluster of every item before dropping, clusters numbered by size (largest 0).
    labels_ : ndarray of int, shape (n_items,)
        Like ``raw_labels_`` with -1 for items of dropped clusters.
    clusters_ : list of list
        Item ids of every kept cluster, largest first.
    positive_, negative_ : scipy.sparse.csr_matrix, shape (n_items, n_items)
        Weighted link votes (see :func:`signed_graph`).
    disagreement_ : float
        Cost of ``raw_labels_`` (see :func:`disagreement`).
    partition_ari_ : ndarray of float64, shape (n_partitions,)
        ARI of every answer with ``raw_labels_`` on the items it sorted.
    """

    def __init__(
        self,
        min_size: int = 5,
        n_init: int = 4,
        max_sweeps: int = 50,
        max_rounds: int = 20,
        random_state: int | np.random.Generator | None = None,
    ) -> None:
        self.min_size = min_size
        self.n_init = n_init
        self.max_sweeps = max_sweeps
        self.max_rounds = max_rounds
        self.random_state = random_state

    def fit(
        self, partitions: Sequence[Partition], sample_weight: npt.ArrayLike | None = None
    ) -> PartitionConsensus:
        """Cluster the items of ``partitions``.

        Parameters
        ----------
        partitions : sequence (n_partitions) of partitions
            Each answer: a sequence of bins, each a sequence of hashable item ids.
        sample_weight : array-like, shape (n_partitions,), optional
            Weight per answer (e.g. its worker's skill); default 1.

        Returns
        -------
        self
        """
        if self.n_init < 1:
            raise ValueError(f"n_init must be at least 1, got {self.n_init}")
        items, positive, negative = signed_graph(partitions, sample_weight)
        net = (positive - negative).tocsr()
        net.eliminate_zeros()
        rng = np.random.default_rng(self.random_state)
        best_labels: IntArray | None = None
        best_cost = math.inf
        for _ in range(self.n_init):
            labels = _local_moves(net, _pivot(net, rng), self.max_sweeps)
            cost = disagreement(labels, positive, negative)
            for _ in range(self.max_rounds):
                merged = _local_moves(net, _merge_clusters(net, labels), self.max_sweeps)
                merged_cost = disagreement(merged, positive, negative)
                if merged_cost >= cost - 1e-9:
                    break
                labels, cost = merged, merged_cost
            if cost < best_cost - 1e-12:
                best_cost, best_labels = cost, labels
        assert best_labels is not None
        raw = _relabel_by_size(best_labels)
        sizes = np.bincount(raw) if raw.size else np.zeros(0, dtype=np.intp)
        keep = sizes >= self.min_size
        labels_out = np.where(keep[raw], raw, -1) if raw.size else raw
        self.items_ = items
        self.positive_ = positive
        self.negative_ = negative
        self.raw_labels_ = raw
        self.labels_ = labels_out
        self.disagreement_ = best_cost if math.isfinite(best_cost) else 0.0
        self.clusters_ = [
            [items[i] for i in np.flatnonzero(raw == c)] for c in np.flatnonzero(keep)
        ]
        index = {item: i for i, item in enumerate(items)}
        scores = []
        for partition in partitions:
            ids = [index[item] for b in partition for item in b]
            bins = [k for k, b in enumerate(partition) for _ in b]
            scores.append(adjusted_rand_index(np.array(bins), raw[np.array(ids, dtype=np.intp)]))
        self.partition_ari_ = np.array(scores, dtype=np.float64)
        return self


def _relabel_by_size(labels: IntArray) -> IntArray:
    if labels.size == 0:
        return labels
    _, inv = np.unique(labels, return_inverse=True)
    sizes = np.bincount(inv)
    first = np.full(sizes.size, labels.size, dtype=np.intp)
    np.minimum.at(first, inv, np.arange(labels.size))
    order = np.lexsort((first, -sizes))  # largest first, ties by first item
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return rank[inv].astype(np.intp)
