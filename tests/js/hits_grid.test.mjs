// static/hits/grid.js: the build page's click cycle and counters (run with `node --test tests/js/`).
import assert from "node:assert/strict";
import { test } from "node:test";

import * as grid from "../../static/hits/grid.js";

const RED = 1;
const BLUE = 4;

test("a colour places, the same colour removes, another colour replaces", () => {
  let cells = grid.emptyGrid();
  let r = grid.applyClick(cells, 10, RED);
  assert.equal(r.reason, "placed");
  assert.equal(r.cells[10], RED);
  assert.equal(cells[10], 0, "the input grid is not modified");
  cells = r.cells;
  r = grid.applyClick(cells, 10, BLUE);
  assert.deepEqual([r.reason, r.cells[10]], ["replaced", BLUE]);
  r = grid.applyClick(r.cells, 10, BLUE);
  assert.deepEqual([r.reason, r.cells[10], r.changed], ["removed", 0, true]);
});

test("the eraser empties any cell and does nothing on an empty one", () => {
  const cells = grid.emptyGrid();
  cells[3] = 2;
  assert.equal(grid.applyClick(cells, 3, 0).cells[3], 0);
  assert.equal(grid.applyClick(cells, 4, 0).changed, false);
});

test("a sixteenth red block is refused; removing one frees a block", () => {
  let cells = grid.emptyGrid();
  for (let i = 0; i < 15; i += 1) cells = grid.applyClick(cells, i, RED).cells;
  assert.deepEqual(grid.counts(cells), [15, 0, 0, 0]);
  const refused = grid.applyClick(cells, 40, RED);
  assert.deepEqual([refused.changed, refused.reason, refused.cells[40]], [false, "limit", 0]);
  // replacing a blue block by red is refused as well
  cells[50] = BLUE;
  assert.equal(grid.applyClick(cells, 50, RED).cells[50], BLUE);
  cells = grid.applyClick(cells, 0, RED).cells; // remove one red
  assert.equal(grid.applyClick(cells, 40, RED).reason, "placed");
});

test("describe and isGrid", () => {
  const cells = grid.emptyGrid();
  assert.equal(grid.describe(cells), "empty");
  cells[0] = 1;
  cells[1] = 1;
  cells[80] = 4;
  assert.equal(grid.describe(cells), "2 red, 1 blue");
  assert.ok(grid.isGrid(cells));
  assert.ok(!grid.isGrid(cells.slice(1)));
  assert.ok(!grid.isGrid([...cells.slice(1), 5]));
  assert.ok(!grid.isGrid([...cells.slice(1), 1.5]));
});
