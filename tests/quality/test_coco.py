"""COCO export: RLE like pycocotools, and an instances document pycocotools can load."""

from __future__ import annotations

import json

import numpy as np
import pytest

from crowdplatform.quality.coco import (
    CocoBuilder,
    area,
    bbox,
    compress_counts,
    decode,
    decompress_counts,
    encode,
    encode_uncompressed,
)
from crowdplatform.quality.geometry import OutlineConsensus, iou, rasterize_polygon

pytestmark = pytest.mark.filterwarnings(
    "ignore:__array__ implementation doesn't accept a copy keyword:DeprecationWarning"
)

try:  # test-only dependency: the comparisons with it skip without it, the rest still runs
    from pycocotools import coco as coco_api
    from pycocotools import mask as mask_api
except ImportError:  # pragma: no cover - depends on the environment
    coco_api = mask_api = None

needs_pycocotools = pytest.mark.skipif(
    mask_api is None, reason="pycocotools (test-only dependency) is not installed"
)


def _masks(rng: np.random.Generator) -> list[np.ndarray]:
    out = []
    for _ in range(60):
        h, w = (int(v) for v in rng.integers(1, 40, 2))
        m = rng.random((h, w)) < rng.random()
        out.append(m)
    full = np.ones((7, 5), dtype=bool)
    out += [full, ~full, np.zeros((1, 1), dtype=bool), np.ones((1, 1), dtype=bool)]
    big = np.zeros((300, 400), dtype=bool)
    big[20:280, 30:390] = True  # long runs: counts need several 5-bit groups
    big[100:120, 50:60] = False
    out.append(big)
    return out


def test_uncompressed_rle_by_hand() -> None:
    # Column-major: columns [1,0,0], [1,1,0] -> 1 0 0 1 1 0 -> runs 0,1,2,2,1.
    mask = np.array([[1, 1], [0, 1], [0, 0]], dtype=bool)
    assert encode_uncompressed(mask) == {"size": [3, 2], "counts": [0, 1, 2, 2, 1]}
    assert encode_uncompressed(~mask)["counts"] == [1, 2, 2, 1]
    assert area(encode_uncompressed(mask)) == 3
    assert bbox(mask) == [0.0, 0.0, 2.0, 2.0]
    assert bbox(np.zeros((3, 3), dtype=bool)) == [0.0, 0.0, 0.0, 0.0]


@needs_pycocotools
def test_rle_equals_pycocotools_encode_and_round_trips() -> None:
    for mask in _masks(np.random.default_rng(0)):
        theirs = mask_api.encode(np.asfortranarray(mask.astype(np.uint8)))
        ours = encode(mask)
        assert ours["size"] == list(theirs["size"])
        assert ours["counts"] == theirs["counts"].decode("ascii")
        assert np.array_equal(decode(ours), mask)
        assert np.array_equal(decode(encode_uncompressed(mask)), mask)
        assert area(ours) == int(mask_api.area(theirs))
        assert bbox(ours) == [float(v) for v in mask_api.toBbox(theirs)]
        # pycocotools decodes ours, and we decode theirs.
        assert np.array_equal(mask_api.decode({**ours, "counts": ours["counts"].encode()}), mask)
        assert np.array_equal(decode(theirs), mask)


@needs_pycocotools
def test_uncompressed_counts_agree_with_pycocotools_frpyobjects() -> None:
    mask = _masks(np.random.default_rng(1))[-1]
    raw = encode_uncompressed(mask)
    theirs = mask_api.frPyObjects(raw, *raw["size"])
    assert theirs["counts"].decode("ascii") == encode(mask)["counts"]


def test_compressed_strings_round_trip_signed_differences() -> None:
    counts = [0, 5, 3, 1, 40, 2, 1_000_000, 7, 0, 1]  # differences two back go negative
    assert decompress_counts(compress_counts(counts)) == counts
    with pytest.raises(ValueError):
        decompress_counts("0" + chr(48 + 0x20))  # says "more follows", then ends
    with pytest.raises(ValueError, match="sum"):
        decode({"size": [2, 2], "counts": [1, 2]})


def _consensus_document() -> tuple[dict, list[np.ndarray]]:
    """Two images, consensus masks of two workers' outlines, names as categories."""
    h, w = 120, 160
    builder = CocoBuilder()
    masks = []
    shapes = {
        "Mug": [(10, 10), (60, 12), (58, 70), (12, 66)],
        "cup": [(80, 20), (150, 30), (120, 100)],
    }
    for n, file_name in enumerate(["a.png", "b.png"]):
        image_id = builder.add_image(file_name, w, h)
        outlines = [
            [np.array(p, dtype=float) + (n, 0) for p in shapes.values()],
            [np.array(p, dtype=float) + (n + 1, 1) for p in shapes.values()],
        ]
        names = [list(shapes), [" mug", "Cup"]]
        model = OutlineConsensus().fit(outlines, (h, w), names=names)
        for k, obj in enumerate(model.objects_):
            mode = "rle" if k == 0 else "polygon"
            builder.add_annotation(
                image_id,
                obj.name or "object",
                obj.mask,
                segmentation=mode,
                score=obj.agreement,
                extra={"support": obj.support},
            )
            masks.append(obj.mask)
    return builder.to_dict(), masks


@needs_pycocotools
def test_instances_document_loads_in_pycocotools_and_round_trips(tmp_path) -> None:
    document, masks = _consensus_document()
    path = tmp_path / "instances.json"
    path.write_text(json.dumps(document))  # JSON-serialisable as it is
    coco = coco_api.COCO(str(path))
    assert sorted(c["name"] for c in coco.loadCats(coco.getCatIds())) == ["cup", "mug"]
    assert len(coco.getImgIds()) == 2
    ann_ids = coco.getAnnIds()
    assert len(ann_ids) == 4
    for ann_id, mask in zip(sorted(ann_ids), masks, strict=True):
        ann = coco.loadAnns(ann_id)[0]
        decoded = coco.annToMask(ann).astype(bool)
        if isinstance(ann["segmentation"], dict):
            assert np.array_equal(decoded, mask)  # RLE is exact
        else:
            assert iou(decoded, mask) > 0.9  # polygons trace pixel centres
        assert ann["area"] == mask.sum()
        assert ann["bbox"] == bbox(mask)
        assert 0 < ann["score"] <= 1 and ann["support"] == 2
    first_seen = []
    for ann in document["annotations"]:
        if ann["category_id"] not in first_seen:
            first_seen.append(ann["category_id"])
    assert first_seen == [1, 2]  # ids from 1 in order of first appearance


def test_categories_come_from_names_in_order_of_first_appearance() -> None:
    builder = CocoBuilder()
    image = builder.add_image("x.png", 8, 6)
    square = rasterize_polygon([(1, 1), (5, 1), (5, 5), (1, 5)], 6, 8)
    for name in ["Red  mug", "can", "red mug", "CAN", "box"]:
        builder.add_annotation(image, name, square)
    document = builder.to_dict()
    assert [(c["id"], c["name"]) for c in document["categories"]] == [
        (1, "Red mug"),
        (2, "can"),
        (3, "box"),
    ]
    assert [a["category_id"] for a in document["annotations"]] == [1, 2, 1, 2, 3]


def test_builder_refuses_mismatches_and_keeps_fixed_categories() -> None:
    builder = CocoBuilder(categories=["box", "can"], strict=True)
    image = builder.add_image("x.png", 8, 6)
    square = rasterize_polygon([(1, 1), (5, 1), (5, 5), (1, 5)], 6, 8)
    builder.add_annotation(image, "CAN", square)
    assert builder.to_dict()["annotations"][0]["category_id"] == 2
    with pytest.raises(ValueError, match="unknown category"):
        builder.add_annotation(image, "mug", square)
    with pytest.raises(ValueError, match="shape"):
        builder.add_annotation(image, "box", np.zeros((8, 6), dtype=bool))
    with pytest.raises(ValueError, match="unknown image"):
        builder.add_annotation(99, "box", square)
    with pytest.raises(ValueError, match="already used"):
        builder.add_image("y.png", 8, 6, image_id=image)
    with pytest.raises(ValueError, match="blank"):
        CocoBuilder(categories=["  "])
