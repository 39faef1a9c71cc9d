// The grade kind's task page: items side by side (images, animated images, videos, or 9 x 9
// block grids drawn with grid.js), each with a 1..10 grade. On submit the answer
// {grades: {item_id: n}} goes into #hit-answer as JSON. Every item must be graded; the same
// grade for every item stops the first submit with a reminder (the better one must score
// higher) -- a second submit sends it anyway.
import { drawGrid, isGrid } from "./grid.js";

const LOW = 1;
const HIGH = 10;

const root = document.getElementById("grade-kind");
if (root) init(root);

function init(root) {
  const preview = root.dataset.preview === "1";
  const draftKey = root.dataset.draft || "";
  const items = JSON.parse(document.getElementById("grade-items").textContent);
  const form = root.closest("form");
  const answerField = document.getElementById("hit-answer");
  const message = root.querySelector("#grade-message");
  const cards = [...root.querySelectorAll(".grade-item")];
  const grades = new Array(items.length).fill(0);
  let warnedSame = false;

  items.forEach((item, i) => {
    const box = cards[i].querySelector(".grade-grid");
    if (box && isGrid(item.grid)) drawGrid(box, item.grid, { label: `Item ${i + 1}` });
  });

  function show(i) {
    const v = grades[i];
    cards[i].querySelector(".grade-value").textContent = v ? `${v} / ${HIGH}` : "–";
    cards[i].classList.toggle("graded", v > 0);
  }

  function answer() {
    const out = {};
    items.forEach((item, i) => {
      if (grades[i]) out[item.id] = grades[i];
    });
    return { grades: out };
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
    const saved = document.getElementById("grade-saved")?.textContent;
    for (const raw of [saved, answerField?.value, draftKey && sessionStorage.getItem(draftKey)]) {
      if (!raw) continue;
      try {
        const given = JSON.parse(raw).grades || {};
        items.forEach((item, i) => {
          const v = Number(given[item.id]);
          if (Number.isInteger(v) && v >= LOW && v <= HIGH) {
            grades[i] = v;
            const radio = cards[i].querySelector(`input[value="${v}"]`);
            if (radio) radio.checked = true;
          }
        });
        return;
      } catch {
        /* not JSON */
      }
    }
  }

  restore();
  cards.forEach((_, i) => show(i));

  cards.forEach((card, i) => {
    for (const radio of card.querySelectorAll(".grade-radio")) {
      radio.addEventListener("change", () => {
        grades[i] = Number(radio.value);
        card.classList.remove("missing");
        warnedSame = false;
        show(i);
        if (!grades.includes(0)) message.textContent = "";
        saveDraft();
      });
    }
  });

  if (form && answerField) {
    form.addEventListener("submit", (e) => {
      const missing = grades.map((g, i) => (g ? -1 : i)).filter((i) => i >= 0);
      cards.forEach((card, i) => card.classList.toggle("missing", missing.includes(i)));
      if (missing.length) {
        e.preventDefault();
        const list = missing.map((i) => i + 1).join(", ");
        message.textContent = `Grade every item before submitting (missing: item${missing.length > 1 ? "s" : ""} ${list}).`;
        cards[missing[0]].querySelector(".grade-radio")?.focus();
        return;
      }
      if (grades.length > 1 && new Set(grades).size === 1 && !warnedSame) {
        e.preventDefault();
        warnedSame = true;
        message.textContent =
          `Every item has grade ${grades[0]}. The better-looking one must score higher — ` +
          "change a grade, or submit again if they really are equally good.";
        return;
      }
      answerField.value = JSON.stringify(answer());
    });
  }
  root.dataset.ready = "1"; // the page is interactive (tests wait for it)
}
