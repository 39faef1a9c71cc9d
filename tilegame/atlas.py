"""The session's tiles compiled into one atlas image (Pillow), cached by content.

Layout: square tiles of ``tile_size`` pixels (``TILEGAME_TILE_SIZE``, default 128), tile
``i`` of the session's tile set at column ``i % columns``, row ``i // columns``, with
``columns = ceil(sqrt(n))``. Each tile is its label's bounding box, scaled (up or down,
keeping its aspect ratio) to fit the square and centred on white.

Caching, two layers:

* a tile crop (decoding the source image is the expensive part) is cached as PNG bytes in
  Django's cache under the source image's SHA-256, the box and the size;
* the atlas is stored once in the default storage under
  ``tilegame/atlas/<key[:2]>/<key>.webp`` (lossless; ``.png`` where that is smaller), where ``key`` is the SHA-256 of the tile list
  (image SHA-256 and box of every tile, in order), the size, the layout version and the
  session's variant: the same tiles in the same order with the same variant reuse the
  same file. The name reveals no label or client.

Per session (``variant``), every tile is re-drawn with a small perturbation
(:func:`tile_perturb`: a sub-pixel shift of its box and the lowest bit of 1 % of its
colour values flipped), so the same image never has the same pixels in two sessions: a
client cannot tell a honeypot (held-back ground truth) from a request by remembering the
hashes of tiles it saw before.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import random
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from django.core.cache import cache
from django.core.files.base import ContentFile
from django.core.files.storage import default_storage
from PIL import Image as PILImage

from crowdplatform.labels.models import Label
from crowdplatform.media.signing import signed_url

LAYOUT_VERSION = 1
TILE_CACHE_SECONDS = 7 * 24 * 3600


@dataclass(frozen=True)
class Atlas:
    """Where the atlas is and how its tiles are laid out."""

    name: str
    tile_size: int
    columns: int
    rows: int
    count: int

    @property
    def url(self) -> str:
        return signed_url(self.name)  # valid MEDIA_URL_EXPIRY_SECONDS, ample for a session

    @property
    def width(self) -> int:
        return self.columns * self.tile_size

    @property
    def height(self) -> int:
        return self.rows * self.tile_size


def atlas_layout(count: int) -> tuple[int, int]:
    """``(columns, rows)`` of an atlas holding ``count`` tiles."""
    columns = max(1, math.ceil(math.sqrt(count)))
    return columns, max(1, math.ceil(count / columns))


def atlas_key(labels: Sequence[Label], tile_size: int, variant: int | None = None) -> str:
    parts = [[label.image.sha256, label.bbox] for label in labels]
    text = json.dumps([LAYOUT_VERSION, tile_size, parts, variant], separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


#: Largest shift of each edge of a perturbed tile, in pixels (sub-pixel, resampled).
JITTER = 1.5
#: Share of a perturbed tile's colour values whose lowest bit is flipped.
NOISE_SHARE = 0.01


def tile_perturb(tile: PILImage.Image, rng: random.Random) -> PILImage.Image:
    """``tile`` re-drawn for one session: resampled from a box whose edges move by up to
    :data:`JITTER` pixels (sub-pixel) and with the lowest bit of :data:`NOISE_SHARE` of
    its colour values flipped. Invisible (a mean change of about one grey level), but no
    two sessions show the same pixels, so a tile's hash says nothing about earlier ones."""
    size = tile.width
    box = (
        rng.uniform(0, JITTER),
        rng.uniform(0, JITTER),
        size - rng.uniform(0, JITTER),
        size - rng.uniform(0, JITTER),
    )
    moved = tile.resize((size, tile.height), PILImage.Resampling.BICUBIC, box=box)
    values = np.array(moved, dtype=np.uint8)
    flat = values.reshape(-1)
    gen = np.random.default_rng(rng.getrandbits(64))
    flat[gen.choice(flat.size, max(1, int(flat.size * NOISE_SHARE)), replace=False)] ^= 1
    return PILImage.fromarray(values, "RGB")


def tile_fit(image_file, bbox: Sequence[int], size: int) -> PILImage.Image:
    """The box ``[x, y, w, h]`` of a stored image as a ``size`` x ``size`` RGB tile.

    Unlike a thumbnail, small boxes are enlarged: a tile always fills its square.
    """
    x, y, w, h = (int(v) for v in bbox)
    image_file.open("rb")
    try:
        with PILImage.open(image_file) as src:
            region = src.convert("RGB").crop((x, y, x + w, y + h))
    finally:
        image_file.close()
    scale = size / max(w, h)
    fitted = (max(1, round(w * scale)), max(1, round(h * scale)))
    region = region.resize(fitted, PILImage.Resampling.LANCZOS)
    tile = PILImage.new("RGB", (size, size), "white")
    tile.paste(region, ((size - region.width) // 2, (size - region.height) // 2))
    return tile


def _tile_image(label: Label, size: int) -> PILImage.Image:
    x, y, w, h = label.bbox
    key = f"tilegame:tile:v{LAYOUT_VERSION}:{label.image.sha256}:{x}:{y}:{w}:{h}:{size}"
    data = cache.get(key)
    if data is not None:
        tile = PILImage.open(io.BytesIO(data))
        tile.load()
        return tile
    tile = tile_fit(label.image.file, label.bbox, size)
    out = io.BytesIO()
    tile.save(out, format="PNG")
    cache.set(key, out.getvalue(), TILE_CACHE_SECONDS)
    return tile


def atlas_encode(sheet: PILImage.Image) -> tuple[str, bytes]:
    """The atlas as lossless WebP when that is smaller than PNG (it nearly always is for
    photos), else PNG: every pixel the same either way, fewer bytes on a phone."""
    png = io.BytesIO()
    sheet.save(png, format="PNG", optimize=True)
    webp = io.BytesIO()
    sheet.save(webp, format="WEBP", lossless=True, method=4)
    if webp.tell() < png.tell():
        return "webp", webp.getvalue()
    return "png", png.getvalue()


def atlas_build(*, labels: Sequence[Label], tile_size: int, variant: int | None = None) -> Atlas:
    """The atlas of ``labels`` (in tile order), built and stored unless it exists.

    With ``variant`` (the game passes a fresh random number per session) every tile is
    :func:`tile_perturb`-ed with a generator seeded by it: the same images in another
    session give other pixels (and another file)."""
    columns, rows = atlas_layout(len(labels))
    key = atlas_key(labels, tile_size, variant)
    base = f"tilegame/atlas/{key[:2]}/{key}"
    cache_key = f"tilegame:atlas:{key}"
    stored = cache.get(cache_key)
    if stored is None:
        stored = next(
            (f"{base}.{ext}" for ext in ("webp", "png") if default_storage.exists(f"{base}.{ext}")),
            None,
        )
    if stored is None:
        sheet = PILImage.new("RGB", (columns * tile_size, rows * tile_size), "white")
        rng = random.Random(variant) if variant is not None else None
        for i, label in enumerate(labels):
            tile = _tile_image(label, tile_size)
            if rng is not None:
                tile = tile_perturb(tile, rng)
            sheet.paste(tile, ((i % columns) * tile_size, (i // columns) * tile_size))
        ext, data = atlas_encode(sheet)
        stored = default_storage.save(f"{base}.{ext}", ContentFile(data))
    cache.set(cache_key, stored, TILE_CACHE_SECONDS)
    return Atlas(name=stored, tile_size=tile_size, columns=columns, rows=rows, count=len(labels))
