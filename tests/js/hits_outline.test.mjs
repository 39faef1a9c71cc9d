// The outline page's own checks (static/hits/outline.js), which tell the worker before the
// server does (hits/kinds/outline.py): self-intersection, area, corner numbers from 1.
// Run with `node --test tests/js/`.
import assert from "node:assert/strict";
import { test } from "node:test";

import { area, firstCrossing, outlineProblem } from "../../static/hits/outline.js";

const square = [[10, 10], [40, 10], [40, 40], [10, 40]];

test("the area of a square and of a triangle, either orientation", () => {
  assert.equal(area(square), 900);
  assert.equal(area([...square].reverse()), 900);
  assert.equal(area([[0, 0], [4, 0], [0, 3]]), 6);
});

test("a bow tie crosses itself between edges 1 and 3 (numbered from 1)", () => {
  const bowtie = [[50, 10], [80, 40], [80, 10], [50, 40]];
  assert.deepEqual(firstCrossing(bowtie), [0, 2]);
  assert.match(outlineProblem(bowtie, 0), /^corner 1: the edge from corner 1 to 2 crosses the edge from corner 3 to 4/);
  assert.equal(firstCrossing(square), null);
  assert.equal(outlineProblem(square, 16), "");
});

test("a corner touching another edge counts as crossing; small and short outlines are refused", () => {
  const touching = [[0, 0], [20, 0], [20, 20], [10, 0.0], [0, 20]]; // corner 4 lies on edge 1
  assert.notEqual(firstCrossing(touching), null);
  assert.match(outlineProblem([[0, 0], [3, 0], [3, 3], [0, 3]], 16), /too small \(9 px²/);
  assert.equal(outlineProblem([[0, 0], [3, 0]], 0), "needs at least 3 corners");
});
