"""The 9 × 9 block grid of seed 000, defined once (PURE: no Django).

The robot's tabletop is 41.4 cm square: 9 × 9 cells of 4.6 cm, one 4.6 cm block per cell,
four colours with 15 blocks each. Cells are row-major codes: 0 empty, 1 red, 2 yellow,
3 green, 4 blue. The build/rate kinds, the imitation API's serializers, the learning code
and the simulated arm import these names; ``static/hits/grid.js`` repeats them for the
browser and ``tests/core/test_grid_constants.py`` checks that the two agree.
"""

from __future__ import annotations

#: Side of the square workspace grid (cells).
SIDE = 9
#: Number of cells in a grid.
N_CELLS = SIDE * SIDE
#: Block colours in cell-code order (code 1..4); code 0 is an empty cell.
COLOURS: tuple[str, ...] = ("red", "yellow", "green", "blue")
#: Number of block colours (K in seed 000).
N_COLOURS = len(COLOURS)
#: Blocks of one colour available to a demonstrator (seed 000, §III-C).
MAX_PER_COLOUR = 15
#: How each colour is drawn (pages, admin review, renders).
COLOUR_HEX: dict[int, str] = {1: "#d64541", 2: "#f2c230", 3: "#3a9d5d", 4: "#3b6fd6"}
#: Cell (and block) edge in centimetres.
CELL_CM = 4.6
