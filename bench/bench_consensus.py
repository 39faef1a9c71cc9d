"""Benchmark: outline (mask) consensus and grouping consensus against plain references.

Run ``python bench/bench_consensus.py``. Two parts, each measured in the same run as a
straightforward peer; the script prints times, ratios and whether the results agree.

1. **Masks**: 10 images of 1024×768, 5 objects each (50 objects), outlined by 5 workers
   (noisy 32-vertex outlines). :class:`OutlineConsensus` (sub-pixel ``fillPoly`` in each
   bounding box, one sparse IoU product, Hungarian matching, weighted vote per bounding
   box) against

   * a per-pixel Python reference (ray casting at every pixel centre, IoU and majority by
     looping over pixels, greedy matching). It is far too slow for the whole set, so it
     runs on one image and on every ``ROW_STEP``-th pixel row, and its time is scaled up
     by (images × ``ROW_STEP``); the output says so;
   * a dense numpy peer (full-image masks, IoU by whole-image ``&``/``|``), on all images.

2. **Groups**: 1,000 crops (10 scenes × 5 objects × 20 crops), every crop shown 5 times in
   trays of 20 from its scene (250 answers, 3 % slips, 10 % spam answers).
   :class:`PartitionConsensus` against the same algorithm (pivot in the same seeded
   order, local moves, merges) written in plain Python over a networkx graph.

Not a timed test: nothing is asserted.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from crowdplatform.quality.geometry import (  # noqa: E402
    OutlineConsensus,
    iou,
    rasterize_polygon,
)
from crowdplatform.quality.partition import (  # noqa: E402
    PartitionConsensus,
    adjusted_rand_index,
    disagreement,
    signed_graph,
)

HEIGHT, WIDTH = 768, 1024
N_IMAGES, N_OBJECTS, N_WORKERS = 10, 5, 5
ROW_STEP = 8


# --------------------------------------------------------------------------- masks data


def make_outlines(rng: np.random.Generator) -> tuple[list[list[list[np.ndarray]]], list]:
    """Per image, per worker, a list of polygons; and the true polygons per image."""
    images, truths = [], []
    for _ in range(N_IMAGES):
        true_polys = []
        for k in range(N_OBJECTS):
            cx = 110 + (k % 3) * 330 + rng.uniform(-30, 30)
            cy = 170 + (k // 3) * 380 + rng.uniform(-30, 30)
            a, b = rng.uniform(50, 120), rng.uniform(50, 120)
            t = np.linspace(0, 2 * math.pi, 32, endpoint=False)
            wobble = 1 + 0.1 * np.sin(3 * t + rng.uniform(0, 6))
            true_polys.append(
                np.stack([cx + a * wobble * np.cos(t), cy + b * wobble * np.sin(t)], 1)
            )
        workers = []
        for _ in range(N_WORKERS):
            order = rng.permutation(N_OBJECTS)
            workers.append(
                [true_polys[i] + rng.normal(0, 3, (32, 2)) + rng.normal(0, 1.5, 2) for i in order]
            )
        images.append(workers)
        truths.append(true_polys)
    return images, truths


# ------------------------------------------------------------- per-pixel Python reference


def _inside(x: float, y: float, poly: list[tuple[float, float]]) -> bool:
    hit = False
    n = len(poly)
    for i in range(n):
        x1, y1 = poly[i]
        x2, y2 = poly[(i + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            hit = not hit
    return hit


def reference_image(workers: list[list[np.ndarray]], row_step: int) -> list[set]:
    """Plain-Python consensus of one image on every ``row_step``-th row: sets of pixels."""
    masks: list[list[set]] = []
    for polys in workers:
        row = []
        for poly in polys:
            pts = [tuple(map(float, p)) for p in poly]
            x0, x1 = (
                max(0, int(min(p[0] for p in pts))),
                min(WIDTH, int(max(p[0] for p in pts)) + 1),
            )
            y0, y1 = (
                max(0, int(min(p[1] for p in pts))),
                min(HEIGHT, int(max(p[1] for p in pts)) + 1),
            )
            pixels = set()
            for r in range(y0 - y0 % row_step, y1, row_step):
                for c in range(x0, x1):
                    if _inside(c + 0.5, r + 0.5, pts):
                        pixels.add((r, c))
            row.append(pixels)
        masks.append(row)

    def pixel_iou(a: set, b: set) -> float:
        inter = sum(1 for p in a if p in b)
        union = len(a) + len(b) - inter
        return inter / union if union else 0.0

    clusters: list[list[set]] = [[m] for m in masks[0]]
    for row in masks[1:]:
        free = list(range(len(row)))
        for cluster in clusters:
            if not free:
                break
            scores = [pixel_iou(cluster[0], row[j]) for j in free]
            best = max(range(len(free)), key=scores.__getitem__)
            if scores[best] >= 0.5:
                cluster.append(row[free.pop(best)])
        clusters.extend([row[j]] for j in free)
    consensus = []
    for cluster in clusters:
        votes: dict[tuple[int, int], int] = {}
        for m in cluster:
            for p in m:
                votes[p] = votes.get(p, 0) + 1
        consensus.append({p for p, v in votes.items() if 2 * v > len(cluster)})
    return consensus


# ------------------------------------------------------------------- dense numpy peer


def dense_image(workers: list[list[np.ndarray]]) -> list[np.ndarray]:
    masks = [[rasterize_polygon(p, HEIGHT, WIDTH) for p in polys] for polys in workers]
    clusters: list[list[np.ndarray]] = [[m] for m in masks[0]]
    for row in masks[1:]:
        free = list(range(len(row)))
        for cluster in clusters:
            if not free:
                break
            scores = [iou(cluster[0], row[j]) for j in free]
            best = int(np.argmax(scores))
            if scores[best] >= 0.5:
                cluster.append(row[free.pop(best)])
        clusters.extend([row[j]] for j in free)
    return [np.sum(c, axis=0) * 2 > len(c) for c in clusters]


def bench_masks() -> None:
    rng = np.random.default_rng(0)
    images, truths = make_outlines(rng)
    start = time.perf_counter()
    models = [OutlineConsensus().fit(workers, (HEIGHT, WIDTH)) for workers in images]
    ours = time.perf_counter() - start
    n_objects = sum(len(m.objects_) for m in models)
    quality = []
    for model, true_polys in zip(models, truths, strict=True):
        for obj in model.objects_:
            quality.append(
                max(iou(obj.mask, rasterize_polygon(t, HEIGHT, WIDTH)) for t in true_polys)
            )

    start = time.perf_counter()
    dense = [dense_image(workers) for workers in images]
    dense_time = time.perf_counter() - start
    dense_areas = sorted(int(m.sum()) for image in dense for m in image)
    our_areas = sorted(o.area for m in models for o in m.objects_)
    area_diff = max(abs(a - b) / b for a, b in zip(our_areas, dense_areas, strict=True))

    start = time.perf_counter()
    reference = reference_image(images[0], ROW_STEP)
    ref_time = time.perf_counter() - start
    ref_scaled = ref_time * N_IMAGES * ROW_STEP
    # Compare on the sampled rows of image 0: pixel agreement of the consensus masks.
    sampled = np.zeros((HEIGHT, WIDTH), dtype=bool)
    sampled[::ROW_STEP] = True
    agree = []
    for pixels in reference:
        ref_mask = np.zeros((HEIGHT, WIDTH), dtype=bool)
        if pixels:
            rr, cc = zip(*pixels, strict=True)
            ref_mask[list(rr), list(cc)] = True
        best = max(iou(o.mask & sampled, ref_mask) for o in models[0].objects_)
        agree.append(best)

    print(
        f"masks: {N_IMAGES} images {WIDTH}x{HEIGHT}, {N_WORKERS} workers x "
        f"{N_IMAGES * N_OBJECTS} objects -> {n_objects} consensus objects, "
        f"IoU with truth min {min(quality):.3f} mean {np.mean(quality):.3f}"
    )
    print(f"  OutlineConsensus            {ours * 1e3:9.1f} ms")
    print(
        f"  dense numpy peer            {dense_time * 1e3:9.1f} ms   ratio {dense_time / ours:6.1f}x"
        f"   (consensus areas within {100 * area_diff:.2f} %)"
    )
    print(
        f"  per-pixel Python reference  {ref_scaled * 1e3:9.1f} ms   ratio {ref_scaled / ours:6.0f}x"
        f"   (measured {ref_time * 1e3:.0f} ms on 1 of {N_IMAGES} images, every {ROW_STEP}th row;"
        f" scaled x{N_IMAGES * ROW_STEP}; centre-sampled masks agree with ours at IoU >= "
        f"{min(agree):.3f} on those rows)"
    )


# ------------------------------------------------------------------------- groups data


def make_answers(rng: np.random.Generator) -> tuple[list[int], dict[int, int], list]:
    crops, truth, answers = [], {}, []
    next_id = 0
    for scene in range(10):
        ids = []
        for obj in range(5):
            for _ in range(20):
                truth[next_id] = scene * 5 + obj
                ids.append(next_id)
                next_id += 1
        crops += ids
        for _ in range(5):
            order = rng.permutation(ids)
            for start in range(0, len(order), 20):
                tray = [int(i) for i in order[start : start + 20]]
                labels = [truth[i] for i in tray]
                if rng.random() < 0.1:
                    labels = rng.integers(0, int(rng.integers(1, 5)), len(tray)).tolist()
                else:
                    labels = [
                        int(rng.integers(0, 60)) if rng.random() < 0.03 else lab for lab in labels
                    ]
                bins: dict[int, list[int]] = {}
                for i, lab in zip(tray, labels, strict=True):
                    bins.setdefault(lab, []).append(i)
                answers.append(list(bins.values()))
    return crops, truth, answers


def reference_grouping(answers: list, order: list[int], n_items: int) -> dict[int, int]:
    """Pivot (given order), local moves, merges: plain Python over a networkx graph."""
    import networkx as nx

    graph = nx.Graph()
    for answer in answers:
        where = [(item, b) for b, members in enumerate(answer) for item in members]
        for x in range(len(where)):
            for y in range(x + 1, len(where)):
                (u, bu), (v, bv) = where[x], where[y]
                if not graph.has_edge(u, v):
                    graph.add_edge(u, v, w=0.0)
                graph[u][v]["w"] += 1.0 if bu == bv else -1.0
    nodes = list(range(n_items))
    label: dict[int, int] = {}
    next_label = 0
    for v in order:
        if v in label:
            continue
        label[v] = next_label
        for u in graph.neighbors(v) if v in graph else ():
            if u not in label and graph[v][u]["w"] > 0:
                label[u] = next_label
        next_label += 1

    def sweep() -> bool:
        nonlocal next_label
        sizes: dict[int, int] = {}
        for lab in label.values():
            sizes[lab] = sizes.get(lab, 0) + 1
        moved = False
        for v in nodes:
            sums: dict[int, float] = {}
            for u in graph.neighbors(v) if v in graph else ():
                sums[label[u]] = sums.get(label[u], 0.0) + graph[v][u]["w"]
            own = sums.pop(label[v], 0.0)
            best_lab, best = None, 0.0
            for lab, s in sums.items():
                if s > best:
                    best_lab, best = lab, s
            gain = best - own if best_lab is not None else (-own if sizes[label[v]] > 1 else 0.0)
            if gain > 1e-9:
                if best_lab is None:
                    best_lab = next_label
                    next_label += 1
                sizes[label[v]] -= 1
                sizes[best_lab] = sizes.get(best_lab, 0) + 1
                label[v] = best_lab
                moved = True
        return moved

    def merge() -> bool:
        merged_any = False
        while True:
            between: dict[tuple[int, int], float] = {}
            for u, v, data in graph.edges(data=True):
                a, b = label[u], label[v]
                if a != b:
                    key = (min(a, b), max(a, b))
                    between[key] = between.get(key, 0.0) + data["w"]
            best: dict[int, tuple[float, int]] = {}
            for (a, b), s in between.items():
                if s > 1e-9:
                    for x, y in ((a, b), (b, a)):
                        if x not in best or (s, -y) > (best[x][0], -best[x][1]):
                            best[x] = (s, y)
            pairs = [(a, y) for a, (s, y) in best.items() if a < y and best.get(y, (0, -1))[1] == a]
            if not pairs:
                return merged_any
            into = {y: a for a, y in pairs}
            for v in nodes:
                label[v] = into.get(label[v], label[v])
            merged_any = True

    for _ in range(50):
        if not sweep():
            break
    for _ in range(20):
        if not merge():
            break
        for _ in range(50):
            if not sweep():
                break
    return label


def bench_groups() -> None:
    rng = np.random.default_rng(1)
    crops, truth, answers = make_answers(rng)

    start = time.perf_counter()
    model = PartitionConsensus(n_init=1, random_state=0).fit(answers)
    ours = time.perf_counter() - start
    start = time.perf_counter()
    default = PartitionConsensus(random_state=0).fit(answers)
    ours_default = time.perf_counter() - start

    # The reference starts from the pivot order of our single run (random_state=0: the
    # first permutation drawn from default_rng(0)).
    items, positive, negative = signed_graph(answers)
    pivot_order = np.random.default_rng(0).permutation(len(items))
    start = time.perf_counter()
    label = reference_grouping(answers, [int(items[i]) for i in pivot_order], len(items))
    ref_time = time.perf_counter() - start

    truth_labels = [truth[i] for i in items]
    ref_labels = np.array([label[int(i)] for i in items])
    print(f"groups: {len(items)} crops, {len(answers)} answers of 20 (each crop shown 5 times)")
    for name, seconds, labels in (
        ("PartitionConsensus n_init=1", ours, model.raw_labels_),
        ("PartitionConsensus n_init=4", ours_default, default.raw_labels_),
        ("networkx + plain Python", ref_time, ref_labels),
    ):
        cost = disagreement(labels, positive, negative)
        ari = adjusted_rand_index(truth_labels, labels)
        ratio = f"ratio {ref_time / seconds:6.1f}x" if "Python" not in name else " " * 13
        print(
            f"  {name:28s} {seconds * 1e3:9.1f} ms   {ratio}   disagreement {cost:7.0f}"
            f"   ARI vs planted {ari:.3f}   clusters >= 5: {int((np.bincount(labels) >= 5).sum())}"
        )
    planted = disagreement(np.array(truth_labels), positive, negative)
    print(f"  (planted clustering's disagreement: {planted:.0f})")


def main() -> None:
    bench_masks()
    bench_groups()


if __name__ == "__main__":
    main()
