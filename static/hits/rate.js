// The rate and compare kinds' task page: draws each model with grid.js and collects one
// 1..5 rating per model. On submit the answer {ratings: {model_id: n}} goes into #hit-answer
// as JSON. A box with data-grid-from="<json script id>" (the compare kind's "Your model")
// is drawn too and takes no rating.
import { drawGrid, isGrid } from "./grid.js";

const WORDS = { 1: "poor", 2: "fair", 3: "good", 4: "very good", 5: "excellent" };

const root = document.getElementById("rate-kind");
if (root) init(root);

function init(root) {
  const preview = root.dataset.preview === "1";
  const draftKey = root.dataset.draft || "";
  const models = JSON.parse(document.getElementById("rate-models").textContent);
  const form = root.closest("form");
  const answerField = document.getElementById("hit-answer");
  const message = root.querySelector("#rate-message");
  const items = [...root.querySelectorAll(".rate-model")];
  const ratings = new Array(models.length).fill(0);

  models.forEach((m, i) => {
    const box = root.querySelector(`.rate-grid[data-index="${i}"]`);
    if (box && isGrid(m.grid)) drawGrid(box, m.grid, { label: `Model ${i + 1}` });
  });

  for (const box of root.querySelectorAll("[data-grid-from]")) {
    const source = document.getElementById(box.dataset.gridFrom);
    const grid = source ? JSON.parse(source.textContent) : null;
    if (isGrid(grid)) drawGrid(box, grid, { label: box.getAttribute("aria-label") || "" });
  }

  restore();
  items.forEach((_, i) => show(i, ratings[i]));

  function show(i, value) {
    const set = items[i].querySelector(".stars");
    for (const label of set.querySelectorAll(".star")) {
      label.classList.toggle("lit", Number(label.dataset.value) <= value);
    }
    set.querySelector(".star-text").textContent = value ? `${value} · ${WORDS[value]}` : "not rated";
  }

  function answer() {
    const out = {};
    models.forEach((m, i) => {
      if (ratings[i]) out[m.id] = ratings[i];
    });
    return { ratings: out };
  }

  function saveDraft() {
    if (!draftKey || preview) return;
    try {
      sessionStorage.setItem(draftKey, JSON.stringify(answer()));
    } catch {
      /* drafts are a convenience */
    }
  }

  function restore() {
    const saved = document.getElementById("rate-saved")?.textContent;
    for (const raw of [saved, answerField?.value, draftKey && sessionStorage.getItem(draftKey)]) {
      if (!raw) continue;
      try {
        const given = JSON.parse(raw).ratings || {};
        models.forEach((m, i) => {
          const v = Number(given[m.id]);
          if (Number.isInteger(v) && v >= 1 && v <= 5) {
            ratings[i] = v;
            const radio = items[i].querySelector(`input[value="${v}"]`);
            if (radio) radio.checked = true;
          }
        });
        return;
      } catch {
        /* not JSON */
      }
    }
  }

  items.forEach((item, i) => {
    for (const radio of item.querySelectorAll(".rate-radio")) {
      radio.addEventListener("change", () => {
        ratings[i] = Number(radio.value);
        item.classList.remove("missing");
        show(i, ratings[i]);
        if (!ratings.includes(0)) message.textContent = "";
        saveDraft();
      });
    }
    if (preview) return;
    for (const label of item.querySelectorAll(".star")) {
      label.addEventListener("mouseenter", () => show(i, Number(label.dataset.value)));
      label.addEventListener("mouseleave", () => show(i, ratings[i]));
    }
  });

  if (form && answerField) {
    form.addEventListener("submit", (e) => {
      const missing = ratings.map((r, i) => (r ? -1 : i)).filter((i) => i >= 0);
      items.forEach((item, i) => item.classList.toggle("missing", missing.includes(i)));
      if (missing.length) {
        e.preventDefault();
        const list = missing.map((i) => i + 1).join(", ");
        message.textContent = `Rate every model before submitting (missing: model${missing.length > 1 ? "s" : ""} ${list}).`;
        items[missing[0]].querySelector(".rate-radio")?.focus();
        return;
      }
      answerField.value = JSON.stringify(answer());
    });
  }
  root.dataset.ready = "1"; // the page is interactive (tests wait for it)
}
