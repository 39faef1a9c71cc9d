"""One grid definition: the browser's grid.js says what crowdplatform.core.grid says."""

from __future__ import annotations

import json
import re
from pathlib import Path

from crowdplatform.core import grid

GRID_JS = Path(__file__).resolve().parents[2] / "static" / "hits" / "grid.js"


def _const(source: str, name: str) -> str:
    match = re.search(rf"export const {name} = (.+?);\n", source)
    assert match, f"grid.js lost its {name}"
    return match.group(1)


def test_grid_js_constants_equal_the_python_definition():
    source = GRID_JS.read_text()
    assert int(_const(source, "SIDE")) == grid.SIDE
    assert int(_const(source, "MAX_PER_COLOUR")) == grid.MAX_PER_COLOUR
    assert tuple(json.loads(_const(source, "COLOURS"))) == grid.COLOURS
    hex_js = dict(re.findall(r"(\d): \"(#[0-9a-f]{6})\"", _const(source, "COLOUR_HEX")))
    assert {int(k): v for k, v in hex_js.items()} == grid.COLOUR_HEX


def test_every_user_of_the_grid_reads_the_one_definition():
    from hits.kinds import build
    from robots.imitation import _grids

    assert build.COLOURS is grid.COLOURS and _grids.COLOURS is grid.COLOURS
    assert build.MAX_PER_COLOUR == _grids.MAX_BLOCKS_PER_COLOUR == grid.MAX_PER_COLOUR
