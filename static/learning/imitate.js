// The robot's user builds a model and names its parts (seed 000 §V-A, step 1).
// The grid and palette are the build kind's (templates/hits/kinds/_build_colour.html,
// hits/kinds.css); the click cycle is applyClick() of hits/grid.js. On submit the cells go
// into the hidden "grid" field as JSON and each colour's part name into "part_<colour>".
import {
  COLOURS,
  MAX_PER_COLOUR,
  N_CELLS,
  NAMES,
  SIDE,
  applyClick,
  counts,
  describe,
  emptyGrid,
  isGrid,
  paintCell,
} from "../hits/grid.js";

const root = document.getElementById("imitate-builder");
if (root) init(root);

function init(root) {
  const form = document.getElementById("imitate-form");
  const gridField = document.getElementById("imitate-grid");
  const className = document.getElementById("imitate-class-name");
  const message = root.querySelector("#build-message");
  const summary = root.querySelector("#build-summary");
  const max = Number(root.dataset.max) || MAX_PER_COLOUR;
  const cellEls = new Array(N_CELLS);
  for (const el of root.querySelectorAll(".build-cell")) {
    cellEls[Number(el.dataset.row) * SIDE + Number(el.dataset.col)] = el;
  }
  const buttons = [...root.querySelectorAll(".palette-btn")];
  const partInputs = new Map(
    [...root.querySelectorAll(".part-input")].map((el) => [Number(el.dataset.code), el]),
  );
  const draftKey = "imitate-draft";
  let cells = emptyGrid();
  let selected = 1;
  let focus = Math.floor(N_CELLS / 2);

  restore();
  render();

  function say(text) {
    message.textContent = text;
  }

  function render() {
    const c = counts(cells);
    cellEls.forEach((el, i) => {
      paintCell(el, cells[i]);
      el.setAttribute(
        "aria-label",
        `row ${Math.floor(i / SIDE) + 1}, column ${(i % SIDE) + 1}: ${NAMES[cells[i]]}`,
      );
      el.tabIndex = i === focus ? 0 : -1;
    });
    for (const b of buttons) {
      const code = Number(b.dataset.code);
      b.setAttribute("aria-pressed", String(code === selected));
      if (!code) continue;
      const full = c[code - 1] >= max;
      b.querySelector(".count").textContent = String(c[code - 1]);
      b.classList.toggle("full", full);
      b.disabled = full;
    }
    for (const [code, input] of partInputs) {
      const used = c[code - 1] > 0;
      input.setAttribute("aria-required", String(used));
      input.closest(".palette-row").classList.toggle("used", used);
    }
    const total = c.reduce((a, b) => a + b, 0);
    summary.textContent = total
      ? `${total} block${total === 1 ? "" : "s"}: ${describe(cells)}.`
      : "No blocks yet.";
    save();
  }

  function state() {
    return {
      cells: cells.slice(),
      class_name: className.value,
      part_names: [1, 2, 3, 4].map((code) => partInputs.get(code).value),
    };
  }

  function save() {
    try {
      sessionStorage.setItem(draftKey, JSON.stringify(state()));
    } catch {
      /* storage disabled: drafts are a convenience */
    }
  }

  function restore() {
    // A refused form comes back with what was posted; else this tab's draft.
    const posted = JSON.parse(document.getElementById("imitate-form-data")?.textContent || "{}");
    let draft = {};
    try {
      draft = JSON.parse(sessionStorage.getItem(draftKey) || "{}");
    } catch {
      draft = {};
    }
    let postedCells = null;
    try {
      postedCells = posted.grid ? JSON.parse(posted.grid) : null;
    } catch {
      postedCells = null;
    }
    const source = isGrid(postedCells) ? { ...posted, cells: postedCells } : draft;
    if (isGrid(source.cells)) cells = source.cells.slice();
    if (Array.isArray(source.part_names)) {
      for (const [code, input] of partInputs) input.value = source.part_names[code - 1] || "";
    }
    if (!className.value && typeof source.class_name === "string") className.value = source.class_name;
  }

  function click(index) {
    const result = applyClick(cells, index, selected, max);
    if (result.reason === "limit") {
      say(`All ${max} ${COLOURS[selected - 1]} blocks are used.`);
    } else say("");
    cells = result.cells;
    render();
  }

  function choose(code) {
    if (code && counts(cells)[code - 1] >= max) {
      say(`All ${max} ${COLOURS[code - 1]} blocks are used.`);
      return;
    }
    selected = code;
    say("");
    render();
  }

  root.querySelector("#build-grid").addEventListener("click", (e) => {
    const el = e.target.closest(".build-cell");
    if (!el) return;
    focus = Number(el.dataset.row) * SIDE + Number(el.dataset.col);
    click(focus);
  });
  root.querySelector("#build-grid").addEventListener("keydown", (e) => {
    const moves = { ArrowLeft: -1, ArrowRight: 1, ArrowUp: -SIDE, ArrowDown: SIDE };
    if (e.key in moves) {
      const step = moves[e.key];
      const next = focus + step;
      const sameRow = Math.abs(step) !== 1 || Math.floor(next / SIDE) === Math.floor(focus / SIDE);
      if (next >= 0 && next < N_CELLS && sameRow) {
        focus = next;
        render();
        cellEls[focus].focus();
      }
      e.preventDefault();
    } else if (/^[0-4]$/.test(e.key)) {
      choose(Number(e.key));
      e.preventDefault();
    }
  });
  for (const b of buttons) b.addEventListener("click", () => choose(Number(b.dataset.code)));
  root.querySelector("#build-clear").addEventListener("click", () => {
    cells = emptyGrid();
    say("Grid cleared.");
    render();
  });
  for (const input of [className, ...partInputs.values()]) input.addEventListener("input", save);

  form.addEventListener("submit", (e) => {
    const s = state();
    const c = counts(s.cells);
    let problem = null;
    if (!s.class_name.trim()) problem = ["Say what your model is (the class name).", className];
    else if (!c.some(Boolean)) problem = ["Place at least one block on the grid.", cellEls[focus]];
    else {
      for (let i = 0; i < 4 && !problem; i += 1) {
        if (c[i] && !s.part_names[i].trim()) {
          problem = [`Name the ${COLOURS[i]} part (you used ${COLOURS[i]} blocks).`, partInputs.get(i + 1)];
        }
      }
    }
    if (problem) {
      e.preventDefault();
      say(problem[0]);
      problem[1]?.focus();
      return;
    }
    gridField.value = JSON.stringify(s.cells);
    COLOURS.forEach((colour, i) => {
      document.getElementById(`imitate-part-${colour}`).value = c[i] ? s.part_names[i].trim() : "";
    });
    try {
      sessionStorage.removeItem(draftKey);
    } catch {
      /* ignore */
    }
  });
  root.dataset.ready = "1"; // interactive (tests wait for it)
}
