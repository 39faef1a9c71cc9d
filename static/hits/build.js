// The build kind's task page: a 9 x 9 grid, a palette of four colours (15 blocks each)
// and an eraser. The click cycle is applyClick() in grid.js. On submit the answer
// {cells, title, part_names} goes into the wrapper's #hit-answer as JSON.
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
} from "./grid.js";

const root = document.getElementById("build-kind");
if (root) init(root);

function init(root) {
  const preview = root.dataset.preview === "1";
  const partial = root.dataset.specified === "partial";
  const max = Number(root.dataset.max) || MAX_PER_COLOUR;
  const draftKey = root.dataset.draft || "";
  const form = root.closest("form");
  const answerField = document.getElementById("hit-answer");
  const cellEls = new Array(N_CELLS);
  for (const el of root.querySelectorAll(".build-cell")) {
    cellEls[Number(el.dataset.row) * SIDE + Number(el.dataset.col)] = el;
  }
  const buttons = [...root.querySelectorAll(".palette-btn")];
  const partInputs = new Map(
    [...root.querySelectorAll(".part-input")].map((el) => [Number(el.dataset.code), el]),
  );
  const title = root.querySelector("#build-title");
  const message = root.querySelector("#build-message");
  const summary = root.querySelector("#build-summary");
  const usable = (code) => {
    const b = buttons.find((x) => Number(x.dataset.code) === code);
    return b && !b.dataset.unused;
  };

  let cells = emptyGrid();
  let selected = [1, 2, 3, 4].find(usable) ?? 0;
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
      el.tabIndex = i === focus && !preview ? 0 : -1;
    });
    for (const b of buttons) {
      const code = Number(b.dataset.code);
      b.setAttribute("aria-pressed", String(code === selected));
      if (!code) continue;
      const full = c[code - 1] >= max;
      b.querySelector(".count").textContent = String(c[code - 1]);
      b.classList.toggle("full", full);
      b.disabled = preview || Boolean(b.dataset.unused) || full;
      if (!b.dataset.unused) b.title = full ? `All ${max} ${COLOURS[code - 1]} blocks are used` : "";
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
    saveDraft();
  }

  function answer() {
    const given = root.querySelectorAll(".part-name[data-code]");
    const names = ["", "", "", ""];
    if (partial) for (const [code, input] of partInputs) names[code - 1] = input.value.trim();
    else for (const el of given) names[Number(el.dataset.code) - 1] = el.textContent.trim();
    const used = counts(cells).map((n) => n > 0);
    return {
      cells: cells.slice(),
      title: title.value.trim(),
      part_names: names.map((n, i) => (used[i] ? n : "")),
    };
  }

  function problem(a) {
    const c = counts(a.cells);
    if (!c.some(Boolean)) return ["Place at least one block on the grid before submitting.", cellEls[focus]];
    if (partial) {
      for (let i = 0; i < 4; i += 1) {
        if (c[i] && !a.part_names[i]) {
          return [`Name the ${COLOURS[i]} part (you used ${COLOURS[i]} blocks).`, partInputs.get(i + 1)];
        }
      }
      if (!a.title) return ["Give your model a title.", title];
    }
    return null;
  }

  function saveDraft() {
    if (!draftKey || preview) return;
    try {
      sessionStorage.setItem(draftKey, JSON.stringify(answer()));
    } catch {
      /* storage full or disabled: drafts are a convenience */
    }
  }

  function restore() {
    // The submitted answer (shown read-only), a refused answer the wrapper re-rendered
    // into #hit-answer, else this tab's draft.
    const saved = document.getElementById("build-saved")?.textContent;
    for (const raw of [saved, answerField?.value, draftKey && sessionStorage.getItem(draftKey)]) {
      if (!raw) continue;
      try {
        const a = JSON.parse(raw);
        if (!isGrid(a.cells)) continue;
        cells = a.cells.slice();
        if (typeof a.title === "string") title.value = a.title;
        if (partial && Array.isArray(a.part_names)) {
          for (const [code, input] of partInputs) input.value = a.part_names[code - 1] || "";
        }
        return;
      } catch {
        /* not JSON: ignore */
      }
    }
  }

  function click(index) {
    if (preview) return;
    const result = applyClick(cells, index, selected, max);
    if (result.reason === "limit") {
      say(
        `All ${max} ${COLOURS[selected - 1]} blocks are used. Click a ${COLOURS[selected - 1]} ` +
          "block to remove it, or pick another colour.",
      );
    } else say("");
    cells = result.cells;
    render();
  }

  function choose(code) {
    const b = buttons.find((x) => Number(x.dataset.code) === code);
    if (!b || preview || b.dataset.unused) return;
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
    } else if (e.key === "e" || e.key === "E") {
      choose(0);
      e.preventDefault();
    }
  });

  for (const b of buttons) b.addEventListener("click", () => choose(Number(b.dataset.code)));
  root.querySelector("#build-clear").addEventListener("click", () => {
    cells = emptyGrid();
    say("Grid cleared.");
    render();
  });
  for (const input of [title, ...partInputs.values()]) {
    input.addEventListener("input", () => {
      say("");
      saveDraft();
    });
  }

  if (form && answerField) {
    form.addEventListener("submit", (e) => {
      const a = answer();
      const p = problem(a);
      if (p) {
        e.preventDefault();
        say(p[0]);
        p[1]?.focus();
        return;
      }
      answerField.value = JSON.stringify(a);
    });
  }
  root.dataset.ready = "1"; // the page is interactive (tests wait for it)
}
