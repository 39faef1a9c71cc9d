"""COCO export of consensus masks: run-length encoding and the instances document.

Run-length encoding (RLE) is the one ``pycocotools`` uses: the mask is read in
column-major (Fortran) order, ``counts`` alternate runs of 0s and 1s starting with 0s (so
the first count is 0 when the first pixel is set), and ``size`` is ``[height, width]``.
The compressed form is pycocotools' string: every count from the fourth on is stored as
the difference to the count two places earlier, and each number is written as 5-bit
groups, least significant first, in characters ``chr(48 + group)``, bit 0x20 meaning
"more groups follow" and bit 0x10 of the last group the sign. Encoding here is
vectorised with numpy; nothing in this module needs pycocotools (the tests compare with it).

Coordinates follow COCO: polygons are flat ``[x1, y1, x2, y2, ...]`` lists in continuous
image coordinates, boxes are ``[x, y, width, height]`` in pixels.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Literal, TypedDict

import numpy as np
import numpy.typing as npt

from crowdplatform.quality.geometry import mask_to_polygons

__all__ = [
    "CocoBuilder",
    "Rle",
    "area",
    "bbox",
    "compress_counts",
    "decode",
    "decompress_counts",
    "encode",
    "encode_uncompressed",
]

BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]


class Rle(TypedDict):
    """A COCO RLE: ``size`` is ``[height, width]``; ``counts`` a list or pycocotools' string."""

    size: list[int]
    counts: Any


def _runs(mask: npt.ArrayLike) -> tuple[list[int], IntArray]:
    m = np.asarray(mask, dtype=bool)
    if m.ndim != 2:
        raise ValueError(f"a mask is 2-D (height, width), got shape {m.shape}")
    flat = m.ravel(order="F")
    if flat.size == 0:
        return [int(m.shape[0]), int(m.shape[1])], np.zeros(1, dtype=np.int64)
    change = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    edges = np.concatenate([[0], change, [flat.size]])
    counts = np.diff(edges).astype(np.int64)
    if flat[0]:
        counts = np.concatenate([[0], counts])
    return [int(m.shape[0]), int(m.shape[1])], counts


def encode_uncompressed(mask: npt.ArrayLike) -> Rle:
    """Uncompressed COCO RLE of a boolean mask.

    Parameters
    ----------
    mask : array-like of bool, shape (height, width)

    Returns
    -------
    Rle
        ``{"size": [height, width], "counts": [int, ...]}``.
    """
    size, counts = _runs(mask)
    return {"size": size, "counts": [int(c) for c in counts]}


def compress_counts(counts: Sequence[int] | npt.ArrayLike) -> str:
    """pycocotools' string form of a list of run lengths (see the module notes)."""
    c = np.asarray(counts, dtype=np.int64).ravel()
    diffs = c.copy()
    if len(c) > 3:
        diffs[3:] = c[3:] - c[1:-2]
    chars: list[str] = []
    for value in diffs.tolist():
        x = int(value)
        more = True
        while more:
            group = x & 0x1F
            x >>= 5  # arithmetic shift: Python ints keep the sign, like C's long
            more = x != -1 if group & 0x10 else x != 0
            if more:
                group |= 0x20
            chars.append(chr(group + 48))
    return "".join(chars)


def decompress_counts(text: str | bytes) -> list[int]:
    """Run lengths from pycocotools' string form."""
    data = text.encode("ascii") if isinstance(text, str) else bytes(text)
    counts: list[int] = []
    p = 0
    while p < len(data):
        x = 0
        k = 0
        more = True
        while more:
            if p >= len(data):
                raise ValueError("truncated RLE string")
            group = data[p] - 48
            if not 0 <= group < 64:
                raise ValueError(f"invalid RLE character {chr(data[p])!r}")
            x |= (group & 0x1F) << (5 * k)
            more = bool(group & 0x20)
            p += 1
            k += 1
            if not more and group & 0x10:
                x |= -1 << (5 * k)
        if len(counts) > 2:
            x += counts[-2]
        counts.append(x)
    return counts


def encode(mask: npt.ArrayLike) -> Rle:
    """Compressed COCO RLE of a boolean mask, as ``pycocotools.mask.encode`` gives it.

    Parameters
    ----------
    mask : array-like of bool, shape (height, width)

    Returns
    -------
    Rle
        ``{"size": [height, width], "counts": str}`` (a ``str``, JSON-ready; pycocotools
        returns the same characters as ``bytes``).
    """
    size, counts = _runs(mask)
    return {"size": size, "counts": compress_counts(counts)}


def _counts_of(rle: Mapping[str, Any]) -> tuple[int, int, IntArray]:
    height, width = (int(v) for v in rle["size"])
    raw = rle["counts"]
    counts = decompress_counts(raw) if isinstance(raw, str | bytes) else [int(c) for c in raw]
    array = np.asarray(counts, dtype=np.int64)
    if (array < 0).any() or int(array.sum()) != height * width:
        raise ValueError(
            f"RLE counts sum to {int(array.sum())}, the {height}×{width} mask has "
            f"{height * width} pixels"
        )
    return height, width, array


def decode(rle: Mapping[str, Any]) -> BoolArray:
    """Boolean mask of an RLE (compressed or not).

    Parameters
    ----------
    rle : mapping with ``size`` and ``counts``

    Returns
    -------
    ndarray of bool, shape (height, width)
    """
    height, width, counts = _counts_of(rle)
    values = np.arange(len(counts)) % 2 == 1
    flat = np.repeat(values, counts)
    return flat.reshape((height, width), order="F")


def area(rle: Mapping[str, Any]) -> int:
    """Pixels set in an RLE (the sum of its odd-position counts)."""
    _, _, counts = _counts_of(rle)
    return int(counts[1::2].sum())


def bbox(mask_or_rle: npt.ArrayLike | Mapping[str, Any]) -> list[float]:
    """COCO box ``[x, y, width, height]`` of a mask or RLE (``[0, 0, 0, 0]`` when empty)."""
    m = decode(mask_or_rle) if isinstance(mask_or_rle, Mapping) else np.asarray(mask_or_rle)
    rows = np.flatnonzero(m.any(axis=1))
    cols = np.flatnonzero(m.any(axis=0))
    if rows.size == 0:
        return [0.0, 0.0, 0.0, 0.0]
    return [
        float(cols[0]),
        float(rows[0]),
        float(cols[-1] - cols[0] + 1),
        float(rows[-1] - rows[0] + 1),
    ]


class CocoBuilder:
    """Collect images and masks and write a COCO *instances* document.

    Categories come from object names: every new name (spaces collapsed, case kept as
    first seen, compared case-insensitively) gets the next id, starting at 1, in the
    order names are first seen, unless ``categories`` fixes the list up front.

    Parameters
    ----------
    categories : sequence of str, optional
        Category names in id order (ids 1..n). Names not listed are added after them
        unless ``strict``.
    strict : bool, default False
        Refuse annotation names that are not in ``categories``.
    info : mapping, optional
        The document's ``info`` block.
    """

    def __init__(
        self,
        categories: Sequence[str] = (),
        *,
        strict: bool = False,
        info: Mapping[str, Any] | None = None,
    ) -> None:
        self.strict = strict
        self.info = dict(info or {"description": "crowdplatform outline consensus"})
        self._images: list[dict[str, Any]] = []
        self._image_sizes: dict[int, tuple[int, int]] = {}
        self._annotations: list[dict[str, Any]] = []
        self._categories: list[dict[str, Any]] = []
        self._category_ids: dict[str, int] = {}
        for name in categories:
            self._category(name, create=True)

    def _category(self, name: str, *, create: bool) -> int:
        label = " ".join(str(name).split())
        if not label:
            raise ValueError("a category name must not be blank")
        key = label.casefold()
        if key not in self._category_ids:
            if not create:
                raise ValueError(f"unknown category {label!r}")
            new_id = len(self._categories) + 1
            self._category_ids[key] = new_id
            self._categories.append({"id": new_id, "name": label, "supercategory": "object"})
        return self._category_ids[key]

    def add_image(
        self, file_name: str, width: int, height: int, *, image_id: int | None = None
    ) -> int:
        """Add an image; returns its id (next free id unless given)."""
        new_id = image_id if image_id is not None else len(self._images) + 1
        if new_id in self._image_sizes:
            raise ValueError(f"image id {new_id} is already used")
        self._images.append(
            {"id": new_id, "file_name": file_name, "width": int(width), "height": int(height)}
        )
        self._image_sizes[new_id] = (int(height), int(width))
        return new_id

    def add_annotation(
        self,
        image_id: int,
        category: str,
        mask: npt.ArrayLike,
        *,
        segmentation: Literal["rle", "polygon"] = "rle",
        tolerance: float = 0.0,
        score: float | None = None,
        extra: Mapping[str, Any] | None = None,
    ) -> int:
        """Add one object mask; returns the annotation id.

        Parameters
        ----------
        image_id : int
            An id returned by :meth:`add_image`.
        category : str
            The object's name (becomes or selects a category).
        mask : array-like of bool, shape (height, width)
        segmentation : {"rle", "polygon"}, default "rle"
            Compressed RLE (exact, holes kept) or polygons from
            :func:`~crowdplatform.quality.geometry.mask_to_polygons` (for tools that
            only read polygons; falls back to RLE when the mask has no polygon, e.g.
            a single pixel).
        tolerance : float, default 0.0
            Polygon simplification in pixels.
        score : float, optional
            Written as ``score`` (e.g. the consensus agreement).
        extra : mapping, optional
            Further fields for the annotation (e.g. ``{"support": 3}``).

        Returns
        -------
        int
        """
        if image_id not in self._image_sizes:
            raise ValueError(f"unknown image id {image_id}")
        m = np.asarray(mask, dtype=bool)
        if m.shape != self._image_sizes[image_id]:
            raise ValueError(
                f"mask shape {m.shape} differs from image {image_id}'s "
                f"{self._image_sizes[image_id]}"
            )
        category_id = self._category(category, create=not self.strict)
        seg: Any = encode(m)
        if segmentation == "polygon":
            polygons = mask_to_polygons(m, tolerance=tolerance)
            if polygons:
                seg = [[round(float(v), 2) for v in p.ravel()] for p in polygons]
        elif segmentation != "rle":
            raise ValueError(f"segmentation must be 'rle' or 'polygon', got {segmentation!r}")
        ann_id = len(self._annotations) + 1
        annotation: dict[str, Any] = {
            "id": ann_id,
            "image_id": image_id,
            "category_id": category_id,
            "segmentation": seg,
            "area": float(np.count_nonzero(m)),
            "bbox": bbox(m),
            "iscrowd": 0,
        }
        if score is not None:
            annotation["score"] = float(score)
        if extra:
            annotation.update(extra)
        self._annotations.append(annotation)
        return ann_id

    def to_dict(self) -> dict[str, Any]:
        """The COCO instances document (JSON-serialisable)."""
        return {
            "info": dict(self.info),
            "licenses": [],
            "images": [dict(i) for i in self._images],
            "annotations": [dict(a) for a in self._annotations],
            "categories": [dict(c) for c in self._categories],
        }
