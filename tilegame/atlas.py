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
  (image SHA-256 and box of every tile, in order), the size and the layout version: the
  same tiles in the same order reuse the same file. The name reveals no label or client.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass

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


def atlas_key(labels: Sequence[Label], tile_size: int) -> str:
    parts = [[label.image.sha256, label.bbox] for label in labels]
    text = json.dumps([LAYOUT_VERSION, tile_size, parts], separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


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


def atlas_build(*, labels: Sequence[Label], tile_size: int) -> Atlas:
    """The atlas of ``labels`` (in tile order), built and stored unless it exists."""
    columns, rows = atlas_layout(len(labels))
    key = atlas_key(labels, tile_size)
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
        for i, label in enumerate(labels):
            tile = _tile_image(label, tile_size)
            sheet.paste(tile, ((i % columns) * tile_size, (i // columns) * tile_size))
        ext, data = atlas_encode(sheet)
        stored = default_storage.save(f"{base}.{ext}", ContentFile(data))
    cache.set(cache_key, stored, TILE_CACHE_SECONDS)
    return Atlas(name=stored, tile_size=tile_size, columns=columns, rows=rows, count=len(labels))
