"""Outline geometry (seed 002 §III-C): polygon checks, masks, IoU, mask consensus.

An outline HIT answer is a list of polygons, one per object, each with a name. This
module turns them into boolean masks, matches the outlines several workers drew of one
image to each other, and merges every matched group into one consensus mask.

Coordinates
-----------
Vertices are ``(x, y)`` in *continuous image coordinates*, the convention of the browser
page and of COCO: the image covers ``[0, width] × [0, height]`` and pixel ``(row r,
column c)`` is the unit square ``[c, c + 1) × [r, r + 1)``. A vertex on the image's edge
is inside the image.

Rasterisation
-------------
A pixel belongs to a polygon's mask when *more than half of its area* is covered. The
coverage is estimated with OpenCV's scan conversion (``cv2.fillPoly``) on a
``subsample × subsample`` grid inside every pixel (default 4 × 4, 16 sub-pixels); the
per-pixel counts come from ``cv2.resize(..., INTER_AREA)``. Plain ``fillPoly`` at
``subsample=1`` rounds every span's ends to the nearest pixel and fills both ends, which
grows a 4 × 3 rectangle with integer corners to 5 × 4 pixels; the sub-grid keeps areas
unbiased (the 4 × 3 rectangle gives exactly its 12 pixels, like ``pycocotools``).
Polygons are rasterised in their own bounding box, so memory grows with the object, not
with the image.

Consensus
---------
:class:`OutlineConsensus` computes the IoU of every pair of outlines whose bounding boxes
overlap (on the boxes' intersection only), orders workers by how many objects they outlined, and adds one worker at a time:
the Hungarian assignment (:func:`scipy.optimize.linear_sum_assignment`) pairs the
worker's outlines with the objects found so far, scoring a pair by the mean IoU of the
outline with the object's members; pairs below ``min_iou`` are refused and the outline
starts a new object. So an object seen by only some workers is an object with fewer
members (its ``support``), and no object gets two outlines from one worker. Each object's
consensus mask is the (optionally weighted) pixel majority of its members: a pixel is in
when the weight of the members covering it is *strictly more* than ``threshold`` (default
one half) of the members' total weight. Its agreement is the mean IoU of the members with
the consensus (1.0 for an object outlined once: nothing disagrees, look at ``support``).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import cv2
import numpy as np
import numpy.typing as npt
from scipy import sparse
from scipy.optimize import linear_sum_assignment

__all__ = [
    "DEFAULT_MIN_AREA",
    "ConsensusObject",
    "OutlineConsensus",
    "PolygonError",
    "image_done",
    "iou",
    "iou_matrix",
    "mask_to_polygons",
    "polygon_area",
    "polygon_errors",
    "rasterize",
    "rasterize_polygon",
    "validate_polygon",
    "validate_polygons",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.intp]

#: Smallest polygon area accepted by default, in square pixels (a 4 × 4 square).
DEFAULT_MIN_AREA: float = 16.0

#: Fixed-point bits used to hand sub-pixel vertices to ``cv2.fillPoly``.
_SHIFT = 8


class PolygonError(ValueError):
    """An outline polygon that cannot be accepted.

    Parameters
    ----------
    polygon : int
        Index of the polygon in the answer (0-based).
    vertex : int or None
        Index of the offending vertex in that polygon (0-based), or ``None`` when the
        polygon as a whole is wrong (too few vertices, too small).
    message : str
        What is wrong, for the worker.

    Notes
    -----
    The attributes count from 0; ``str(error)`` counts from 1 for people, e.g.
    ``"polygon 2, vertex 3: ..."`` for ``polygon=1, vertex=2``.
    """

    def __init__(self, polygon: int, vertex: int | None, message: str) -> None:
        self.polygon = polygon
        self.vertex = vertex
        self.message = message
        where = f"polygon {polygon + 1}"
        if vertex is not None:
            where += f", vertex {vertex + 1}"
        super().__init__(f"{where}: {message}")


# --------------------------------------------------------------------------- validation


def _as_points(points: Any, polygon: int) -> FloatArray:
    try:
        array = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise PolygonError(polygon, None, "vertices must be pairs of numbers") from None
    if array.ndim != 2 or array.shape[1] != 2:
        if array.size == 0:
            array = array.reshape(0, 2)
        else:
            raise PolygonError(polygon, None, "vertices must be (x, y) pairs")
    bad = np.flatnonzero(~np.isfinite(array).all(axis=1))
    if bad.size:
        raise PolygonError(polygon, int(bad[0]), "coordinates must be finite numbers")
    return array


def polygon_area(points: npt.ArrayLike) -> float:
    """Area of a simple polygon by the shoelace formula.

    Parameters
    ----------
    points : array-like, shape (n, 2)
        Vertices ``(x, y)`` in order (either orientation; not repeated at the end).

    Returns
    -------
    float
        The non-negative area in square pixels.
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 3:
        return 0.0
    x, y = p[:, 0], p[:, 1]
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2.0)


def _orient(p: FloatArray, q: FloatArray, r: FloatArray) -> FloatArray:
    """Sign of the cross product (q - p) × (r - p), broadcast over leading axes."""
    cross = (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
        r[..., 0] - p[..., 0]
    )
    return np.sign(cross)


def _on_segment(p: FloatArray, q: FloatArray, r: FloatArray) -> BoolArray:
    """For collinear p, q, r: is r within the bounding box of segment pq?"""
    return (
        (np.minimum(p[..., 0], q[..., 0]) <= r[..., 0])
        & (r[..., 0] <= np.maximum(p[..., 0], q[..., 0]))
        & (np.minimum(p[..., 1], q[..., 1]) <= r[..., 1])
        & (r[..., 1] <= np.maximum(p[..., 1], q[..., 1]))
    )


def _first_crossing(points: FloatArray) -> tuple[int, int] | None:
    """First pair of non-adjacent edges (a, b), a < b, that touch or cross, else None.

    Edge ``k`` runs from vertex ``k`` to vertex ``k + 1`` (the last one closes the ring).
    All pairs are tested at once (O(n²) memory; outlines have tens to hundreds of
    vertices). Touching counts: a vertex on another edge is a self-intersection.
    """
    n = len(points)
    a_idx, b_idx = np.triu_indices(n, k=2)
    keep = ~((a_idx == 0) & (b_idx == n - 1))  # edges 0 and n-1 share vertex 0
    a_idx, b_idx = a_idx[keep], b_idx[keep]
    if a_idx.size == 0:
        return None
    nxt = np.roll(points, -1, axis=0)
    p1, p2 = points[a_idx], nxt[a_idx]
    q1, q2 = points[b_idx], nxt[b_idx]
    d1, d2 = _orient(p1, p2, q1), _orient(p1, p2, q2)
    d3, d4 = _orient(q1, q2, p1), _orient(q1, q2, p2)
    proper = (d1 * d2 < 0) & (d3 * d4 < 0)
    touch = (
        ((d1 == 0) & _on_segment(p1, p2, q1))
        | ((d2 == 0) & _on_segment(p1, p2, q2))
        | ((d3 == 0) & _on_segment(q1, q2, p1))
        | ((d4 == 0) & _on_segment(q1, q2, p2))
    )
    hits = np.flatnonzero(proper | touch)
    if hits.size == 0:
        return None
    first = hits[0]
    return int(a_idx[first]), int(b_idx[first])


def polygon_errors(
    polygons: Sequence[Any],
    width: float,
    height: float,
    *,
    min_area: float = DEFAULT_MIN_AREA,
) -> list[PolygonError]:
    """Every problem of an outline answer, at most one per polygon.

    Checks, in this order, per polygon: at least 3 vertices (a closing vertex equal to
    the first one is ignored), finite coordinates, every vertex inside the image
    (``0 <= x <= width``, ``0 <= y <= height``), no vertex equal to the previous one,
    no edge folding back onto the previous edge, no two edges touching or crossing, and
    an area of at least ``min_area`` square pixels.

    Parameters
    ----------
    polygons : sequence of array-like, each shape (n_i, 2)
        The answer's polygons, vertices ``(x, y)`` in image coordinates.
    width, height : float
        Image size in pixels.
    min_area : float, default 16.0
        Smallest accepted polygon area in square pixels.

    Returns
    -------
    list of PolygonError
        Empty when the answer is fine; otherwise the first problem of each bad polygon.
    """
    errors: list[PolygonError] = []
    for index, points in enumerate(polygons):
        try:
            validate_polygon(points, width, height, min_area=min_area, index=index)
        except PolygonError as error:
            errors.append(error)
    return errors


def validate_polygon(
    points: Any,
    width: float,
    height: float,
    *,
    min_area: float = DEFAULT_MIN_AREA,
    index: int = 0,
) -> FloatArray:
    """Check one polygon and return its vertices as an array.

    Parameters
    ----------
    points : array-like, shape (n, 2)
        Vertices ``(x, y)`` in order; the ring closes by itself (a last vertex equal
        to the first is dropped).
    width, height : float
        Image size in pixels.
    min_area : float, default 16.0
        Smallest accepted area in square pixels.
    index : int, default 0
        The polygon's index in the answer, used in the error.

    Returns
    -------
    ndarray of float64, shape (n, 2)
        The vertices (without a repeated closing vertex).

    Raises
    ------
    PolygonError
        Naming the polygon and, where one is to blame, the vertex.
    """
    p = _as_points(points, index)
    if len(p) >= 2 and np.array_equal(p[0], p[-1]):
        p = p[:-1]
    n = len(p)
    if n < 3:
        raise PolygonError(index, None, f"needs at least 3 vertices, has {n}")
    outside = np.flatnonzero((p[:, 0] < 0) | (p[:, 0] > width) | (p[:, 1] < 0) | (p[:, 1] > height))
    if outside.size:
        j = int(outside[0])
        raise PolygonError(
            index,
            j,
            f"({p[j, 0]:g}, {p[j, 1]:g}) is outside the {width:g}×{height:g} image",
        )
    prev = np.roll(p, 1, axis=0)
    same = np.flatnonzero((p == prev).all(axis=1))
    if same.size:
        j = int(same[0])
        raise PolygonError(index, j, f"is the same point as vertex {(j - 1) % n + 1}")
    # An edge that doubles back along the previous one (a spike) overlaps it.
    into, out = p - prev, np.roll(p, -1, axis=0) - p
    cross = into[:, 0] * out[:, 1] - into[:, 1] * out[:, 0]
    dot = (into * out).sum(axis=1)
    folds = np.flatnonzero((cross == 0) & (dot < 0))
    if folds.size:
        j = int(folds[0])
        raise PolygonError(index, j, "the outline turns back on itself here")
    crossing = _first_crossing(p)
    if crossing is not None:
        a, b = crossing
        raise PolygonError(
            index,
            a,
            f"the edge from vertex {a + 1} to {(a + 1) % n + 1} crosses the edge "
            f"from vertex {b + 1} to {(b + 1) % n + 1} (outlines must not self-intersect)",
        )
    area = polygon_area(p)
    if area < min_area:
        raise PolygonError(
            index, None, f"is too small ({area:g} px², at least {min_area:g} px² needed)"
        )
    return p


def validate_polygons(
    polygons: Sequence[Any],
    width: float,
    height: float,
    *,
    min_area: float = DEFAULT_MIN_AREA,
) -> list[FloatArray]:
    """Check every polygon of an answer; raise the first problem.

    Parameters
    ----------
    polygons : sequence of array-like, each shape (n_i, 2)
    width, height : float
        Image size in pixels.
    min_area : float, default 16.0

    Returns
    -------
    list of ndarray, each shape (n_i, 2)

    Raises
    ------
    PolygonError
        The first problem found (see :func:`polygon_errors` for all of them).
    """
    return [
        validate_polygon(points, width, height, min_area=min_area, index=i)
        for i, points in enumerate(polygons)
    ]


# ------------------------------------------------------------------------ rasterisation


@dataclass(frozen=True)
class _Region:
    """A mask stored in its bounding box: ``crop`` sits at rows ``top:``, cols ``left:``."""

    top: int
    left: int
    crop: BoolArray

    @property
    def area(self) -> int:
        return int(np.count_nonzero(self.crop))

    def full(self, height: int, width: int) -> BoolArray:
        out = np.zeros((height, width), dtype=bool)
        h, w = self.crop.shape
        out[self.top : self.top + h, self.left : self.left + w] = self.crop
        return out


def _region_of_polygon(points: FloatArray, height: int, width: int, subsample: int) -> _Region:
    if not 1 <= subsample <= 15:
        raise ValueError(f"subsample must be in 1..15, got {subsample}")
    x0 = max(0, math.floor(points[:, 0].min()))
    y0 = max(0, math.floor(points[:, 1].min()))
    x1 = min(width, math.ceil(points[:, 0].max()) + 1)
    y1 = min(height, math.ceil(points[:, 1].max()) + 1)
    if x1 <= x0 or y1 <= y0:
        return _Region(0, 0, np.zeros((0, 0), dtype=bool))
    s = subsample
    # Sub-pixel (i, j) of the crop has its centre at continuous (x0 + (j + .5)/s, ...);
    # OpenCV puts pixel centres on integers, hence the half sub-pixel shift.
    local = (points - (x0, y0)) * s - 0.5
    fixed = np.round(local * (1 << _SHIFT)).astype(np.int32)
    fine = np.zeros(((y1 - y0) * s, (x1 - x0) * s), dtype=np.uint8)
    cv2.fillPoly(fine, [fixed.reshape(-1, 1, 2)], s * s, lineType=cv2.LINE_8, shift=_SHIFT)
    if s == 1:
        crop = fine > 0
    else:
        counts = cv2.resize(fine, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
        crop = 2 * counts.astype(np.int32) > s * s
    return _Region(y0, x0, crop)


def rasterize_polygon(
    points: npt.ArrayLike, height: int, width: int, *, subsample: int = 4
) -> BoolArray:
    """Boolean mask of one polygon (see the module notes for the pixel rule).

    Parameters
    ----------
    points : array-like, shape (n, 2)
        Vertices ``(x, y)`` in continuous image coordinates. Parts outside the image
        are clipped.
    height, width : int
        Image size in pixels.
    subsample : int, default 4
        Sub-grid per pixel side used to estimate coverage (1..15); 1 is plain
        ``cv2.fillPoly``.

    Returns
    -------
    ndarray of bool, shape (height, width)
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(p) < 3:
        return np.zeros((height, width), dtype=bool)
    return _region_of_polygon(p, height, width, subsample).full(height, width)


def rasterize(
    polygons: Sequence[npt.ArrayLike], height: int, width: int, *, subsample: int = 4
) -> BoolArray:
    """Union of several polygons' masks.

    Parameters
    ----------
    polygons : sequence of array-like, each shape (n_i, 2)
    height, width : int
    subsample : int, default 4

    Returns
    -------
    ndarray of bool, shape (height, width)
    """
    out = np.zeros((height, width), dtype=bool)
    for points in polygons:
        out |= rasterize_polygon(points, height, width, subsample=subsample)
    return out


def mask_to_polygons(
    mask: npt.ArrayLike, *, tolerance: float = 0.0, min_vertices: int = 3
) -> list[FloatArray]:
    """Outer outlines of a mask's connected parts (``cv2.findContours``), for display/COCO.

    The vertices run through the centres of the boundary pixels (``+ 0.5`` in continuous
    coordinates), so rasterising them loses up to half a pixel along the edge, and holes
    are not represented: use RLE (:mod:`crowdplatform.quality.coco`) when pixels matter.

    Parameters
    ----------
    mask : array-like of bool, shape (height, width)
    tolerance : float, default 0.0
        Douglas–Peucker simplification in pixels (``cv2.approxPolyDP``); 0 keeps only
        the corners of the pixel staircase (``CHAIN_APPROX_SIMPLE``).
    min_vertices : int, default 3
        Parts whose outline has fewer vertices (single pixels, thin lines) are left out.

    Returns
    -------
    list of ndarray of float64, each shape (n_i, 2)
        ``(x, y)`` vertices, largest part first.
    """
    m = np.ascontiguousarray(np.asarray(mask, dtype=bool), dtype=np.uint8)
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    out: list[tuple[float, FloatArray]] = []
    for contour in contours:
        c = contour
        if tolerance > 0:
            c = cv2.approxPolyDP(c, tolerance, True)
        points = c.reshape(-1, 2).astype(np.float64) + 0.5
        if len(points) >= min_vertices:
            out.append((polygon_area(points), points))
    out.sort(key=lambda t: -t[0])
    return [points for _, points in out]


# --------------------------------------------------------------------------------- IoU


def iou(a: npt.ArrayLike, b: npt.ArrayLike) -> float:
    """Intersection over union of two boolean masks of the same shape (0.0 if both empty)."""
    ma, mb = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    if ma.shape != mb.shape:
        raise ValueError(f"masks differ in shape: {ma.shape} vs {mb.shape}")
    union = np.count_nonzero(ma | mb)
    return float(np.count_nonzero(ma & mb) / union) if union else 0.0


def _iou_from_sparse(a: sparse.csr_matrix, b: sparse.csr_matrix) -> FloatArray:
    inter = (a @ b.T).toarray().astype(np.float64)
    area_a = np.asarray(a.sum(axis=1), dtype=np.float64).reshape(-1, 1)
    area_b = np.asarray(b.sum(axis=1), dtype=np.float64).reshape(1, -1)
    union = area_a + area_b - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(union > 0, inter / union, 0.0)
    return np.asarray(out, dtype=np.float64)


def iou_matrix(masks_a: npt.ArrayLike, masks_b: npt.ArrayLike) -> FloatArray:
    """IoU of every mask of ``masks_a`` with every mask of ``masks_b``.

    Parameters
    ----------
    masks_a : array-like of bool, shape (m, height, width)
    masks_b : array-like of bool, shape (n, height, width)

    Returns
    -------
    ndarray of float64, shape (m, n)
        Computed as one sparse product of the pixel-indicator matrices.
    """
    a = np.asarray(masks_a, dtype=bool)
    b = np.asarray(masks_b, dtype=bool)
    if a.shape[1:] != b.shape[1:]:
        raise ValueError(f"masks differ in shape: {a.shape[1:]} vs {b.shape[1:]}")
    sa = sparse.csr_matrix(a.reshape(len(a), -1).astype(np.int32))
    sb = sparse.csr_matrix(b.reshape(len(b), -1).astype(np.int32))
    return _iou_from_sparse(sa, sb)


# --------------------------------------------------------------------------- consensus


@dataclass(frozen=True)
class ConsensusObject:
    """One object found in an image by matching several workers' outlines.

    Attributes
    ----------
    members : tuple of (int, int)
        ``(worker, polygon)`` indices of the outlines merged into this object, at most
        one per worker.
    support : int
        Number of members (workers who outlined the object).
    agreement : float
        Mean IoU of the members with the consensus mask (1.0 for a single member).
    name : str or None
        The most common member name (case-folded, spaces collapsed; ties: the name of
        the member that joined the object first), if names were given.
    top, left : int
        Position of ``crop`` in the image.
    crop : ndarray of bool, shape (h, w)
        The consensus mask inside its bounding box.
    shape : tuple of int
        ``(height, width)`` of the image.
    """

    members: tuple[tuple[int, int], ...]
    support: int
    agreement: float
    name: str | None
    top: int
    left: int
    crop: BoolArray
    shape: tuple[int, int]

    @property
    def mask(self) -> BoolArray:
        """The consensus mask, shape ``(height, width)``."""
        return _Region(self.top, self.left, self.crop).full(*self.shape)

    @property
    def area(self) -> int:
        """Pixels in the consensus mask."""
        return int(np.count_nonzero(self.crop))


def _normalise_name(name: Any) -> str | None:
    if name is None:
        return None
    text = " ".join(str(name).split()).casefold()
    return text or None


def _vote(regions: Sequence[_Region], weights: FloatArray, threshold: float) -> _Region:
    tops = [r.top for r in regions if r.crop.size]
    if not tops:
        return _Region(0, 0, np.zeros((0, 0), dtype=bool))
    live = [(r, w) for r, w in zip(regions, weights, strict=True) if r.crop.size]
    top = min(r.top for r, _ in live)
    left = min(r.left for r, _ in live)
    bottom = max(r.top + r.crop.shape[0] for r, _ in live)
    right = max(r.left + r.crop.shape[1] for r, _ in live)
    votes = np.zeros((bottom - top, right - left), dtype=np.float64)
    for r, w in live:
        h, wd = r.crop.shape
        votes[r.top - top : r.top - top + h, r.left - left : r.left - left + wd] += w * r.crop
    crop = votes > threshold * float(weights.sum())
    return _Region(top, left, crop)


def _pairwise_iou(regions: Sequence[_Region]) -> FloatArray:
    """IoU of every pair of regions; only pairs whose boxes overlap are intersected."""
    n = len(regions)
    sim = np.zeros((n, n))
    if n == 0:
        return sim
    box = np.array(
        [(r.top, r.left, r.top + r.crop.shape[0], r.left + r.crop.shape[1]) for r in regions]
    ).reshape(n, 4)
    overlap = (
        (box[:, None, 0] < box[None, :, 2])
        & (box[None, :, 0] < box[:, None, 2])
        & (box[:, None, 1] < box[None, :, 3])
        & (box[None, :, 1] < box[:, None, 3])
    )
    for i, j in zip(*np.nonzero(np.triu(overlap, k=1)), strict=True):
        sim[i, j] = sim[j, i] = _region_iou(regions[int(i)], regions[int(j)])
    areas = np.array([r.area for r in regions])
    np.fill_diagonal(sim, (areas > 0).astype(np.float64))
    return sim


def _region_iou(a: _Region, b: _Region) -> float:
    if not a.crop.size or not b.crop.size:
        return 0.0
    top, left = max(a.top, b.top), max(a.left, b.left)
    bottom = min(a.top + a.crop.shape[0], b.top + b.crop.shape[0])
    right = min(a.left + a.crop.shape[1], b.left + b.crop.shape[1])
    inter = 0
    if bottom > top and right > left:
        sa = a.crop[top - a.top : bottom - a.top, left - a.left : right - a.left]
        sb = b.crop[top - b.top : bottom - b.top, left - b.left : right - b.left]
        inter = int(np.count_nonzero(sa & sb))
    union = a.area + b.area - inter
    return inter / union if union else 0.0


class OutlineConsensus:
    """Match several workers' outlines of one image and merge them per object.

    Parameters
    ----------
    min_iou : float, default 0.5
        Smallest mean IoU at which an outline joins an object found so far.
    threshold : float, default 0.5
        A pixel is in the consensus when the members covering it hold strictly more than
        this share of the members' total weight (0.5: majority).
    min_support : int, default 1
        Objects with fewer members are left out of ``objects_`` (still in ``clusters_``).
    subsample : int, default 4
        Rasterisation sub-grid (see :func:`rasterize_polygon`).

    Attributes
    ----------
    clusters_ : list of list of (int, int)
        Every object's members as ``(worker, polygon)``, in the order found.
    objects_ : list of ConsensusObject
        Objects with at least ``min_support`` members, most supported first (ties:
        larger first).
    iou_ : ndarray of float64, shape (n_outlines, n_outlines)
        IoU of every pair of outlines, rows in ``outlines_`` order.
    outlines_ : list of (int, int)
        ``(worker, polygon)`` of every outline, the row order of ``iou_``.
    """

    def __init__(
        self,
        min_iou: float = 0.5,
        threshold: float = 0.5,
        min_support: int = 1,
        subsample: int = 4,
    ) -> None:
        self.min_iou = min_iou
        self.threshold = threshold
        self.min_support = min_support
        self.subsample = subsample

    def fit(
        self,
        outlines: Sequence[Sequence[npt.ArrayLike]],
        image_shape: tuple[int, int],
        *,
        names: Sequence[Sequence[Any]] | None = None,
        sample_weight: npt.ArrayLike | None = None,
    ) -> OutlineConsensus:
        """Rasterise, match and merge polygons.

        Parameters
        ----------
        outlines : sequence (n_workers) of sequence of array-like, each shape (n_v, 2)
            Each worker's polygons of this image (validated beforehand).
        image_shape : (int, int)
            ``(height, width)`` of the image.
        names : sequence (n_workers) of sequence of str, optional
            The object name typed for each polygon.
        sample_weight : array-like, shape (n_workers,), optional
            Worker weights (e.g. skill) for the pixel vote; default all 1.

        Returns
        -------
        self
        """
        height, width = image_shape
        regions = [
            [
                _region_of_polygon(
                    np.asarray(p, dtype=np.float64).reshape(-1, 2), height, width, self.subsample
                )
                for p in worker
            ]
            for worker in outlines
        ]
        return self._fit_regions(regions, (height, width), names, sample_weight)

    def fit_masks(
        self,
        masks: Sequence[Sequence[npt.ArrayLike]],
        *,
        names: Sequence[Sequence[Any]] | None = None,
        sample_weight: npt.ArrayLike | None = None,
    ) -> OutlineConsensus:
        """Like :meth:`fit`, from boolean masks of shape ``(height, width)`` instead."""
        shape: tuple[int, int] | None = None
        regions: list[list[_Region]] = []
        for worker in masks:
            row: list[_Region] = []
            for m in worker:
                arr = np.asarray(m, dtype=bool)
                if shape is None:
                    shape = (int(arr.shape[0]), int(arr.shape[1]))
                elif arr.shape != shape:
                    raise ValueError(f"masks differ in shape: {arr.shape} vs {shape}")
                rows = np.flatnonzero(arr.any(axis=1))
                cols = np.flatnonzero(arr.any(axis=0))
                if rows.size:
                    crop = arr[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1].copy()
                    row.append(_Region(int(rows[0]), int(cols[0]), crop))
                else:
                    row.append(_Region(0, 0, np.zeros((0, 0), dtype=bool)))
            regions.append(row)
        return self._fit_regions(regions, shape or (0, 0), names, sample_weight)

    def _fit_regions(
        self,
        regions: list[list[_Region]],
        shape: tuple[int, int],
        names: Sequence[Sequence[Any]] | None,
        sample_weight: npt.ArrayLike | None,
    ) -> OutlineConsensus:
        height, width = shape
        n_workers = len(regions)
        weights = (
            np.ones(n_workers)
            if sample_weight is None
            else np.asarray(sample_weight, dtype=np.float64).reshape(-1)
        )
        if weights.shape != (n_workers,):
            raise ValueError(f"sample_weight needs {n_workers} values, got {weights.shape}")
        if (weights < 0).any() or not np.isfinite(weights).all():
            raise ValueError("sample_weight must be finite and non-negative")
        if names is not None and [len(n) for n in names] != [len(r) for r in regions]:
            raise ValueError("names must give one name per polygon of every worker")

        keys = [(w, i) for w, row in enumerate(regions) for i in range(len(row))]
        flat = [regions[w][i] for w, i in keys]
        index = {k: n for n, k in enumerate(keys)}
        sim = _pairwise_iou(flat)

        # Workers with more outlines first: their objects seed the clusters.
        order = sorted(range(n_workers), key=lambda w: (-len(regions[w]), w))
        clusters: list[list[int]] = []
        for w in order:
            mine = np.array([index[(w, i)] for i in range(len(regions[w]))], dtype=np.intp)
            if mine.size == 0:
                continue
            matched: set[int] = set()
            if clusters:
                member = np.zeros((len(clusters), len(keys)))
                for c, cluster in enumerate(clusters):
                    member[c, cluster] = 1.0 / len(cluster)
                affinity = member @ sim[:, mine]
                rows, cols = linear_sum_assignment(-affinity)
                for c, j in zip(rows, cols, strict=True):
                    if affinity[c, j] >= self.min_iou and affinity[c, j] > 0:
                        clusters[c].append(int(mine[j]))
                        matched.add(int(j))
            clusters.extend([int(mine[j])] for j in range(len(mine)) if j not in matched)

        objects: list[ConsensusObject] = []
        for cluster in clusters:
            member_regions = [flat[m] for m in cluster]
            member_weights = np.array([weights[keys[m][0]] for m in cluster])
            if member_weights.sum() <= 0:
                member_weights = np.ones(len(cluster))
            consensus = _vote(member_regions, member_weights, self.threshold)
            agreement = float(np.mean([_region_iou(r, consensus) for r in member_regions]))
            name = None
            if names is not None:
                given = [_normalise_name(names[keys[m][0]][keys[m][1]]) for m in cluster]
                counted = Counter(n for n in given if n is not None)
                if counted:
                    top = max(counted.values())
                    name = next(n for n in given if n is not None and counted[n] == top)
            objects.append(
                ConsensusObject(
                    members=tuple(sorted(keys[m] for m in cluster)),
                    support=len(cluster),
                    agreement=agreement,
                    name=name,
                    top=consensus.top,
                    left=consensus.left,
                    crop=consensus.crop,
                    shape=(height, width),
                )
            )
        self.outlines_ = keys
        self.iou_ = sim
        self.clusters_ = [[keys[m] for m in cluster] for cluster in clusters]
        kept = [o for o in objects if o.support >= self.min_support]
        kept.sort(key=lambda o: (-o.support, -o.area))
        self.objects_ = kept
        return self


# ------------------------------------------------------------------------ all-done rule


def image_done(
    all_done: Sequence[bool], *, rule: Literal["one", "majority"] = "one", k: int = 3
) -> bool:
    """Has an image been outlined completely (it leaves the outline pool)?

    Parameters
    ----------
    all_done : sequence of bool
        The "all done" flag of every answer for the image, oldest first.
    rule : {"one", "majority"}, default "one"
        ``"one"``: one worker saying all done is enough (the seed's rule).
        ``"majority"``: more than half of the last ``k`` answers said all done (older
        answers saw fewer outlines); with fewer than ``k`` answers so far, the ones there
        are must already form that majority of ``k``.
    k : int, default 3
        Window for ``"majority"``.

    Returns
    -------
    bool
    """
    flags = [bool(f) for f in all_done]
    if rule == "one":
        return any(flags)
    if rule == "majority":
        if k < 1:
            raise ValueError(f"k must be at least 1, got {k}")
        return sum(flags[-k:]) * 2 > k
    raise ValueError(f"rule must be 'one' or 'majority', got {rule!r}")
