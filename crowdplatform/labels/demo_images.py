"""Small demo pictures drawn with Pillow when the demo loads (nothing is downloaded).

:func:`render` draws one object of a kind (``"sponge"``, ``"fork"``, ...) as a 128 × 128
PNG. ``variant`` changes colours, size, position and tilt deterministically, so the same
``(kind, variant)`` always gives the same bytes (and therefore the same stored image).
"""

from __future__ import annotations

import io
import random
from collections.abc import Callable

from PIL import Image, ImageDraw

SIZE = 128
Draw = Callable[[ImageDraw.ImageDraw, random.Random, tuple[int, int, int]], None]

# Hues per kind, so a kind looks like itself across variants.
PALETTE = {
    "sponge": [(244, 208, 63), (120, 200, 90), (250, 180, 60)],
    "pillow": [(236, 236, 250), (250, 210, 220), (200, 225, 250)],
    "towel": [(90, 170, 220), (230, 120, 120), (150, 210, 160)],
    "ball": [(220, 60, 60), (60, 120, 220), (240, 160, 40)],
    "orange": [(245, 150, 30), (250, 170, 50)],
    "duck": [(250, 215, 40), (245, 200, 60)],
    "block": [(170, 120, 70), (200, 60, 60), (70, 110, 200)],
    "mug": [(250, 250, 250), (60, 60, 70), (30, 120, 180)],
    "brick": [(170, 70, 50), (150, 60, 45)],
    "fork": [(150, 155, 168), (130, 132, 145)],
    "knife": [(160, 165, 178), (140, 142, 152)],
    "spoon": [(155, 160, 172), (135, 138, 148)],
    "plate": [(250, 250, 250), (225, 235, 245), (245, 235, 215)],
    "bowl": [(240, 240, 245), (200, 80, 60), (80, 140, 200)],
    "cup": [(250, 250, 250), (230, 200, 160), (120, 180, 140)],
    "bottle": [(60, 150, 90), (90, 170, 220), (150, 100, 60)],
    "can": [(210, 40, 40), (40, 90, 180), (200, 200, 210)],
    "jar": [(200, 220, 230), (220, 200, 150)],
}


def _shade(colour: tuple[int, int, int], factor: float) -> tuple[int, int, int]:
    r, g, b = colour
    return (
        max(0, min(255, int(r * factor))),
        max(0, min(255, int(g * factor))),
        max(0, min(255, int(b * factor))),
    )


def _sponge(d, rng, c):
    d.rounded_rectangle((24, 40, 104, 92), radius=8, fill=c, outline=_shade(c, 0.7), width=2)
    d.rectangle((24, 40, 104, 50), fill=(60, 140, 70))
    for _ in range(14):
        x, y = rng.randint(30, 98), rng.randint(55, 88)
        r = rng.randint(2, 4)
        d.ellipse((x - r, y - r, x + r, y + r), fill=_shade(c, 0.75))


def _pillow(d, rng, c):
    d.rounded_rectangle((18, 34, 110, 96), radius=22, fill=c, outline=_shade(c, 0.75), width=3)
    d.line((30, 65, 98, 65), fill=_shade(c, 0.85), width=2)
    for x, y in ((22, 38), (106, 38), (22, 92), (106, 92)):
        d.ellipse((x - 5, y - 5, x + 5, y + 5), fill=_shade(c, 0.8))


def _towel(d, rng, c):
    for i in range(3):
        y = 36 + i * 18
        d.rounded_rectangle((26, y, 102, y + 22), radius=6, fill=_shade(c, 1 - 0.08 * i))
    for x in range(30, 100, 8):
        d.line((x, 96, x, 102), fill=_shade(c, 0.7), width=2)


def _ball(d, rng, c):
    d.ellipse((28, 28, 100, 100), fill=c, outline=_shade(c, 0.6), width=2)
    d.arc((10, 40, 80, 110), 270, 360, fill=(250, 250, 250), width=4)
    d.arc((48, 18, 118, 88), 90, 180, fill=(250, 250, 250), width=4)


def _orange(d, rng, c):
    d.ellipse((30, 32, 98, 100), fill=c, outline=_shade(c, 0.7), width=2)
    d.ellipse((60, 28, 70, 38), fill=(90, 140, 50))
    for _ in range(10):
        x, y = rng.randint(42, 86), rng.randint(46, 88)
        d.point((x, y), fill=_shade(c, 0.8))


def _duck(d, rng, c):
    d.ellipse((28, 58, 100, 100), fill=c)
    d.ellipse((56, 30, 92, 66), fill=c)
    d.polygon([(90, 46), (108, 50), (90, 56)], fill=(240, 130, 30))
    d.ellipse((74, 40, 80, 46), fill=(20, 20, 20))


def _block(d, rng, c):
    top = [(64, 24), (104, 44), (64, 64), (24, 44)]
    left = [(24, 44), (64, 64), (64, 106), (24, 86)]
    right = [(64, 64), (104, 44), (104, 86), (64, 106)]
    d.polygon(top, fill=_shade(c, 1.2))
    d.polygon(left, fill=c)
    d.polygon(right, fill=_shade(c, 0.75))


def _mug(d, rng, c):
    d.rounded_rectangle((30, 34, 86, 100), radius=6, fill=c, outline=_shade(c, 0.6), width=3)
    d.arc((72, 46, 106, 86), 270, 90, fill=_shade(c, 0.6), width=7)
    d.ellipse((30, 28, 86, 40), fill=_shade(c, 0.85), outline=_shade(c, 0.6), width=2)


def _brick(d, rng, c):
    d.rectangle((18, 44, 110, 90), fill=c, outline=_shade(c, 0.6), width=2)
    for x in (36, 64, 92):
        d.ellipse((x - 7, 60, x + 7, 74), fill=_shade(c, 0.6))


def _fork(d, rng, c):
    d.rounded_rectangle((60, 56, 68, 112), radius=3, fill=c)
    d.rounded_rectangle((46, 40, 82, 60), radius=6, fill=c)
    for x in (47, 56, 65, 74):
        d.rectangle((x, 12, x + 6, 44), fill=c)


def _knife(d, rng, c):
    d.rounded_rectangle((58, 70, 70, 116), radius=4, fill=(90, 60, 40))
    d.polygon([(58, 72), (58, 14), (72, 26), (70, 72)], fill=c, outline=_shade(c, 0.7))


def _spoon(d, rng, c):
    d.rounded_rectangle((60, 58, 68, 114), radius=3, fill=c)
    d.ellipse((46, 12, 82, 62), fill=c, outline=_shade(c, 0.75), width=2)
    d.ellipse((54, 20, 74, 50), fill=_shade(c, 1.1))


def _plate(d, rng, c):
    d.ellipse((14, 30, 114, 100), fill=c, outline=_shade(c, 0.75), width=2)
    d.ellipse((34, 44, 94, 86), outline=_shade(c, 0.85), width=2)


def _bowl(d, rng, c):
    d.chord((18, 20, 110, 108), 0, 180, fill=c, outline=_shade(c, 0.7), width=2)
    d.ellipse((18, 54, 110, 74), fill=_shade(c, 0.8), outline=_shade(c, 0.65), width=2)
    d.rectangle((50, 104, 78, 110), fill=_shade(c, 0.7))


def _cup(d, rng, c):
    d.polygon([(36, 40), (84, 40), (78, 96), (42, 96)], fill=c, outline=_shade(c, 0.7))
    d.arc((72, 50, 100, 80), 270, 90, fill=_shade(c, 0.7), width=5)
    d.ellipse((22, 94, 98, 106), fill=_shade(c, 0.9), outline=_shade(c, 0.7))


def _bottle(d, rng, c):
    d.rounded_rectangle((44, 46, 84, 114), radius=10, fill=c)
    d.polygon([(50, 48), (58, 26), (70, 26), (78, 48)], fill=c)
    d.rectangle((57, 12, 71, 28), fill=(240, 240, 240))
    d.rectangle((44, 70, 84, 90), fill=(245, 240, 225))


def _can(d, rng, c):
    d.rectangle((40, 28, 88, 104), fill=c)
    d.ellipse((40, 20, 88, 36), fill=_shade(c, 1.25), outline=_shade(c, 0.7), width=2)
    d.ellipse((40, 96, 88, 112), fill=_shade(c, 0.8))
    d.rectangle((40, 56, 88, 72), fill=(245, 245, 245))


def _jar(d, rng, c):
    d.rounded_rectangle((34, 34, 94, 110), radius=14, fill=c, outline=_shade(c, 0.7), width=2)
    d.rectangle((40, 20, 88, 36), fill=(180, 140, 60))
    d.rectangle((44, 60, 84, 84), fill=(250, 250, 240))


DRAWERS: dict[str, Draw] = {
    "sponge": _sponge,
    "pillow": _pillow,
    "towel": _towel,
    "ball": _ball,
    "orange": _orange,
    "duck": _duck,
    "block": _block,
    "mug": _mug,
    "brick": _brick,
    "fork": _fork,
    "knife": _knife,
    "spoon": _spoon,
    "plate": _plate,
    "bowl": _bowl,
    "cup": _cup,
    "bottle": _bottle,
    "can": _can,
    "jar": _jar,
}


def render(kind: str, variant: int = 0) -> bytes:
    """One PNG of ``kind`` (a key of :data:`DRAWERS`); deterministic per ``variant``."""
    rng = random.Random(f"{kind}:{variant}")
    colour = PALETTE[kind][variant % len(PALETTE[kind])]
    colour = _shade(colour, rng.uniform(0.9, 1.05))
    background = tuple(rng.randint(205, 240) for _ in range(3))
    layer = Image.new("RGB", (SIZE, SIZE), background)
    DRAWERS[kind](ImageDraw.Draw(layer), rng, colour)
    tilted = layer.rotate(
        rng.uniform(-18, 18), resample=Image.Resampling.BICUBIC, fillcolor=background
    )
    scale = rng.uniform(0.8, 1.0)
    side = int(SIZE * scale)
    small = tilted.resize((side, side), Image.Resampling.LANCZOS)
    canvas = Image.new("RGB", (SIZE, SIZE), background)
    canvas.paste(small, (rng.randint(0, SIZE - side), rng.randint(0, SIZE - side)))
    out = io.BytesIO()
    canvas.save(out, format="PNG", optimize=True)
    return out.getvalue()
