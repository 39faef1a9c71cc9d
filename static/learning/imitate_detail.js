// Where an imitation request stands (templates/learning/imitate_detail.html). Grids are
// drawn with hits/grid.js; while the robot is still working, the page asks it to move on
// (POST advance/) every few seconds and reloads when something changed. Everything shown
// comes from the server, so a reload never loses anything.
import { drawGrid } from "../hits/grid.js";

for (const el of document.querySelectorAll(".grid-drawing[data-cells]")) {
  const cells = el.dataset.cells.split(",").map(Number);
  drawGrid(el, cells, { label: el.dataset.label || "" });
}

const root = document.getElementById("imitation");
const OPEN = new Set(["collecting", "rating", "training", "building"]);
const POLL_MS = 3000;

function csrf() {
  const match = document.cookie.match(/(?:^|;\s*)csrftoken=([^;]+)/);
  return match ? decodeURIComponent(match[1]) : "";
}

function signature(state) {
  return JSON.stringify([
    state.status,
    state.build_campaign?.progress?.approved,
    state.rate_campaign?.progress?.approved,
    state.goal_model?.status,
    state.practice?.finished,
    state.job?.status,
  ]);
}

async function poll(last) {
  try {
    const response = await fetch(root.dataset.advanceUrl, {
      method: "POST",
      headers: { "X-CSRFToken": csrf(), Accept: "application/json" },
      credentials: "same-origin",
    });
    if (response.ok) {
      const state = await response.json();
      const now = signature(state);
      if (now !== last) {
        window.location.reload();
        return;
      }
      last = now;
      if (!OPEN.has(state.status)) return;
    }
  } catch {
    /* offline for a moment: try again */
  }
  window.setTimeout(() => poll(last), POLL_MS);
}

if (root) {
  root.dataset.ready = "1";
  const shown = JSON.parse(document.getElementById("imitation-state").textContent);
  if (OPEN.has(shown.status)) window.setTimeout(() => poll(signature(shown)), 500);
}
