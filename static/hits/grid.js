// The 9 x 9 block grid shared by the build and rate pages (and by node's tests).
// Cells are row-major cell codes: 0 empty, 1 red, 2 yellow, 3 green, 4 blue — the same
// codes as hits/kinds/build.py. Pure functions first; DOM helpers touch `document` only
// when called.

export const SIDE = 9;
export const N_CELLS = SIDE * SIDE;
export const MAX_PER_COLOUR = 15;
export const COLOURS = ["red", "yellow", "green", "blue"];
export const NAMES = ["empty", ...COLOURS];
// The same values as crowdplatform/core/grid.py (tests/core/test_grid_constants.py checks).
export const COLOUR_HEX = { 1: "#d64541", 2: "#f2c230", 3: "#3a9d5d", 4: "#3b6fd6" };

export function emptyGrid() {
  return new Array(N_CELLS).fill(0);
}

/** Blocks per colour: [red, yellow, green, blue]. */
export function counts(cells) {
  const out = [0, 0, 0, 0];
  for (const c of cells) if (c >= 1 && c <= 4) out[c - 1] += 1;
  return out;
}

/**
 * The click cycle of the build page. `selected` is a colour code 1..4, or 0 for the eraser.
 * - eraser: the clicked cell becomes empty;
 * - colour C on a cell of colour C: the block is removed (the cell becomes empty);
 * - colour C on an empty cell or a cell of another colour: a C block is placed there,
 *   unless all `max` C blocks are used — then nothing changes (reason "limit").
 * Returns {cells, changed, reason}; `cells` is a new array, the input is never modified.
 */
export function applyClick(cells, index, selected, max = MAX_PER_COLOUR) {
  const next = cells.slice();
  if (index < 0 || index >= N_CELLS) return { cells: next, changed: false, reason: "outside" };
  const current = cells[index];
  if (selected === 0 || current === selected) {
    next[index] = 0;
    return { cells: next, changed: current !== 0, reason: current ? "removed" : "empty" };
  }
  if (counts(cells)[selected - 1] >= max) return { cells: next, changed: false, reason: "limit" };
  next[index] = selected;
  return { cells: next, changed: true, reason: current ? "replaced" : "placed" };
}

/** "3 red, 2 blue" (or "empty"). */
export function describe(cells) {
  const c = counts(cells);
  const parts = COLOURS.map((name, i) => (c[i] ? `${c[i]} ${name}` : "")).filter(Boolean);
  return parts.length ? parts.join(", ") : "empty";
}

/** Whether `value` is a list of 81 integer codes 0..4. */
export function isGrid(value) {
  return (
    Array.isArray(value) &&
    value.length === N_CELLS &&
    value.every((c) => Number.isInteger(c) && c >= 0 && c <= 4)
  );
}

/** Paint one cell element (a button of the build grid or a span of a drawn grid). */
export function paintCell(el, code) {
  el.dataset.code = String(code);
  el.style.backgroundColor = code ? COLOUR_HEX[code] : "";
}

/**
 * Draw a read-only grid into `container` (replacing its children): a CSS grid of 81
 * spans with an accessible description. Returns the container.
 */
export function drawGrid(container, cells, { label = "" } = {}) {
  const doc = container.ownerDocument;
  container.replaceChildren();
  container.classList.add("grid-drawing");
  container.setAttribute("role", "img");
  container.setAttribute("aria-label", `${label ? label + ": " : ""}${describe(cells)}`);
  for (let i = 0; i < N_CELLS; i += 1) {
    const span = doc.createElement("span");
    span.className = "grid-cell";
    paintCell(span, cells[i] || 0);
    container.appendChild(span);
  }
  return container;
}
