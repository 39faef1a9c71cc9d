// The group kind's task page: sort the crops of the tray into bins the worker makes.
// Three ways to move a crop, all ending in moveTo():
//  - drag it (pointer events: mouse, touch and pen alike) onto a bin, the tray or "New bin";
//  - tap/click crops to select them, then tap a bin (or "New bin", or the tray);
//  - keyboard on a focused crop: a number key picks its bin (bins+1 makes a new one, 0 is
//    the tray), or the arrow keys choose a target and Enter drops it (Escape cancels).
// On submit every crop must be in a bin; the answer {bins: [[crop ids], ...]} (empty bins
// left out) goes into #hit-answer as JSON.

const DRAG_THRESHOLD = 6; // px the pointer moves before a press becomes a drag

const root = document.getElementById("group-kind");
if (root) init(root);

function init(root) {
  const preview = root.dataset.preview === "1";
  const draftKey = root.dataset.draft || "";
  const crops = JSON.parse(document.getElementById("group-crops").textContent);
  const form = root.closest("form");
  const answerField = document.getElementById("hit-answer");
  const tray = root.querySelector("#group-tray");
  const trayCrops = root.querySelector("#group-tray-crops");
  const trayCount = root.querySelector("#group-tray-count");
  const binsEl = root.querySelector("#group-bins");
  const newBin = root.querySelector("#group-new");
  const status = root.querySelector("#group-status");
  const message = root.querySelector("#group-message");
  const buttons = new Map(); // crop id -> button
  const order = new Map(); // crop id -> position in the payload (1-based)
  for (const b of root.querySelectorAll(".group-crop")) buttons.set(b.dataset.id, b);
  crops.forEach((c, i) => order.set(c.id, i + 1));
  const selected = new Set();
  let binSerial = 0;
  let picking = null; // keyboard: {crop, index} of the highlighted target while choosing

  // ------------------------------------------------------------------ bins and moves
  function bins() {
    return [...binsEl.querySelectorAll(".group-bin")];
  }

  function makeBin() {
    binSerial += 1;
    const bin = document.createElement("section");
    bin.className = "group-bin group-target";
    bin.dataset.target = `bin-${binSerial}`;
    const head = document.createElement("header");
    head.className = "group-bin-head";
    const title = document.createElement("h3");
    title.className = "group-zone-title";
    const count = document.createElement("span");
    count.className = "group-count";
    const put = document.createElement("button");
    put.type = "button";
    put.className = "group-put";
    put.textContent = "Put here";
    const remove = document.createElement("button");
    remove.type = "button";
    remove.className = "group-remove";
    remove.textContent = "×";
    remove.addEventListener("click", (e) => {
      e.stopPropagation();
      moveTo([...bin.querySelectorAll(".group-crop")], "tray", { keepSelection: true });
      bin.remove();
      refresh();
      saveDraft();
    });
    head.append(title, count, put, remove);
    const list = document.createElement("div");
    list.className = "group-crops";
    bin.append(head, list);
    binsEl.appendChild(bin);
    bin.addEventListener("click", (e) => {
      if (e.target.closest(".group-crop") || e.target.closest(".group-remove")) return;
      if (selected.size) moveTo([...selected], bin);
    });
    refresh();
    return bin;
  }

  function listOf(target) {
    return target === tray ? trayCrops : target.querySelector(".group-crops");
  }

  /** Move crop buttons to a target: the tray, a bin element, or "new" (a new bin). */
  function moveTo(list, target, { keepSelection = false } = {}) {
    if (preview || !list.length) return null;
    const where = target === "new" ? makeBin() : target === "tray" ? tray : target;
    const box = listOf(where);
    for (const crop of list) box.appendChild(crop);
    // the tray keeps the payload order, so a crop put back is found where it was
    if (where === tray) {
      [...box.children]
        .sort((a, b) => order.get(a.dataset.id) - order.get(b.dataset.id))
        .forEach((el) => box.appendChild(el));
    }
    if (!keepSelection) clearSelection();
    message.textContent = "";
    refresh();
    saveDraft();
    const name = where === tray ? "the tray" : `bin ${bins().indexOf(where) + 1}`;
    status.textContent = `${list.length === 1 ? "Picture" : `${list.length} pictures`} moved to ${name}.`;
    return where;
  }

  function refresh() {
    const all = bins();
    all.forEach((bin, i) => {
      const n = bin.querySelectorAll(".group-crop").length;
      bin.querySelector(".group-zone-title").textContent = `Bin ${i + 1}`;
      bin.querySelector(".group-count").textContent = String(n);
      bin.setAttribute("aria-label", `Bin ${i + 1}, ${n} picture${n === 1 ? "" : "s"}`);
      bin.querySelector(".group-remove").setAttribute("aria-label", `Remove bin ${i + 1}`);
      bin.querySelector(".group-put").setAttribute("aria-label", `Put the selected pictures into bin ${i + 1}`);
      bin.classList.toggle("empty", n === 0);
    });
    const left = trayCrops.querySelectorAll(".group-crop").length;
    trayCount.textContent = String(left);
    tray.classList.toggle("empty", left === 0);
    if (left === 0) tray.classList.remove("missing");
    for (const [id, b] of buttons) {
      const bin = b.closest(".group-bin");
      const place = bin ? `in bin ${all.indexOf(bin) + 1}` : "in the tray";
      b.setAttribute("aria-label", `Picture ${order.get(id)}, ${place}${selected.has(b) ? ", selected" : ""}`);
    }
    root.classList.toggle("has-selection", selected.size > 0);
  }

  function toggle(crop) {
    if (selected.has(crop)) selected.delete(crop);
    else selected.add(crop);
    crop.classList.toggle("selected", selected.has(crop));
    crop.setAttribute("aria-pressed", selected.has(crop) ? "true" : "false");
    refresh();
    status.textContent = selected.size
      ? `${selected.size} selected: tap a bin, “New bin” or the tray to move ${selected.size === 1 ? "it" : "them"}.`
      : "";
  }

  function clearSelection() {
    for (const c of selected) {
      c.classList.remove("selected");
      c.setAttribute("aria-pressed", "false");
    }
    selected.clear();
  }

  function answer() {
    return {
      bins: bins()
        .map((bin) => [...bin.querySelectorAll(".group-crop")].map((c) => c.dataset.id))
        .filter((ids) => ids.length),
    };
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
    const saved = document.getElementById("group-saved")?.textContent;
    for (const raw of [saved, answerField?.value, draftKey && sessionStorage.getItem(draftKey)]) {
      if (!raw) continue;
      try {
        const given = JSON.parse(raw).bins;
        if (!Array.isArray(given)) continue;
        for (const ids of given) {
          const list = (Array.isArray(ids) ? ids : []).map((id) => buttons.get(id)).filter(Boolean);
          const free = list.filter((b) => !b.closest(".group-bin"));
          if (!free.length) continue;
          const bin = makeBin();
          for (const b of free) listOf(bin).appendChild(b);
        }
        return;
      } catch {
        /* not JSON */
      }
    }
  }

  // ------------------------------------------------------------------ click / tap
  // A press that does not become a drag is a tap: it toggles the crop on pointerup (a
  // browser may not follow every tap with a click). Clicks from a pointer (detail > 0) are
  // then ignored; keyboard clicks (Enter/Space, detail 0) toggle.
  for (const crop of buttons.values()) {
    crop.addEventListener("click", (e) => {
      e.stopPropagation();
      if (preview || e.detail > 0) return;
      toggle(crop);
    });
  }
  tray.addEventListener("click", (e) => {
    if (e.target.closest(".group-crop")) return;
    if (selected.size) moveTo([...selected], "tray");
  });
  newBin?.addEventListener("click", () => {
    if (selected.size) moveTo([...selected], "new");
    else {
      makeBin();
      status.textContent = `Bin ${bins().length} made: move pictures into it.`;
    }
  });

  // ------------------------------------------------------------------ drag (pointer events)
  let press = null; // {crop, id, x, y, dragging, ghost, over, list}

  function targetAt(x, y) {
    const el = document.elementFromPoint(x, y);
    const hit = el && el.closest(".group-target");
    return hit && root.contains(hit) ? hit : null;
  }

  function highlight(el) {
    if (press.over === el) return;
    press.over?.classList.remove("drop-over");
    press.over = el;
    el?.classList.add("drop-over");
  }

  function startDrag(e) {
    press.dragging = true;
    press.list = selected.has(press.crop) ? [...selected] : [press.crop];
    const ghost = press.crop.cloneNode(true);
    ghost.removeAttribute("id");
    ghost.className = "group-crop group-ghost";
    ghost.setAttribute("aria-hidden", "true");
    if (press.list.length > 1) ghost.dataset.many = String(press.list.length);
    document.body.appendChild(ghost);
    press.ghost = ghost;
    for (const c of press.list) c.classList.add("dragging");
    moveGhost(e);
  }

  function moveGhost(e) {
    const g = press.ghost;
    g.style.left = `${e.clientX - g.offsetWidth / 2}px`;
    g.style.top = `${e.clientY - g.offsetHeight / 2}px`;
    highlight(targetAt(e.clientX, e.clientY));
    const edge = 48;
    if (e.clientY < edge) window.scrollBy(0, -12);
    else if (e.clientY > window.innerHeight - edge) window.scrollBy(0, 12);
  }

  function endDrag(drop) {
    if (!press) return;
    const { crop, dragging, ghost, over, list } = press;
    press = null;
    if (!dragging) {
      if (drop) toggle(crop); // a tap
      return;
    }
    ghost.remove();
    over?.classList.remove("drop-over");
    for (const c of list) c.classList.remove("dragging");
    if (!drop || !over) return;
    const target = over.dataset.target === "new" ? "new" : over.dataset.target === "tray" ? "tray" : over;
    if (target !== "new" && target !== "tray" && list.every((c) => c.closest(".group-bin") === target)) return;
    moveTo(list, target);
    crop.focus({ preventScroll: true });
  }

  if (!preview) {
    for (const crop of buttons.values()) {
      crop.addEventListener("pointerdown", (e) => {
        if (e.button !== 0 || press?.dragging) return; // a second finger does not start a drag
        press = { crop, id: e.pointerId, x: e.clientX, y: e.clientY, dragging: false, over: null };
        try {
          crop.setPointerCapture(e.pointerId);
        } catch {
          /* synthetic pointers */
        }
      });
      crop.addEventListener("pointermove", (e) => {
        if (!press || press.id !== e.pointerId) return;
        if (!press.dragging) {
          if (Math.hypot(e.clientX - press.x, e.clientY - press.y) < DRAG_THRESHOLD) return;
          startDrag(e);
        }
        e.preventDefault();
        moveGhost(e);
      });
      crop.addEventListener("pointerup", (e) => {
        if (press && press.id === e.pointerId) endDrag(true);
      });
      crop.addEventListener("pointercancel", (e) => {
        if (press && press.id === e.pointerId) endDrag(false);
      });
      crop.addEventListener("lostpointercapture", (e) => {
        if (press && press.id === e.pointerId) endDrag(press.dragging);
      });
    }
  }

  // ------------------------------------------------------------------ keyboard
  function targets() {
    return [...bins(), newBin, tray];
  }

  function targetName(t) {
    if (t === newBin) return "a new bin";
    if (t === tray) return "the tray";
    const n = t.querySelectorAll(".group-crop").length;
    return `bin ${bins().indexOf(t) + 1} (${n} picture${n === 1 ? "" : "s"})`;
  }

  function showPick() {
    for (const t of targets()) t.classList.toggle("key-target", picking && t === targets()[picking.index]);
    if (picking) status.textContent = `Drop into ${targetName(targets()[picking.index])}? Enter drops, Escape cancels.`;
  }

  function stopPicking() {
    picking = null;
    for (const t of targets()) t.classList.remove("key-target");
  }

  function keyMove(crop, target) {
    const list = selected.has(crop) ? [...selected] : [crop, ...selected];
    stopPicking();
    moveTo(list, target);
    crop.focus();
  }

  if (!preview) {
    for (const crop of buttons.values()) {
      crop.addEventListener("keydown", (e) => {
        if (e.altKey || e.ctrlKey || e.metaKey) return;
        if (/^[0-9]$/.test(e.key)) {
          e.preventDefault();
          const n = Number(e.key);
          const all = bins();
          if (n === 0) keyMove(crop, "tray");
          else if (n <= all.length) keyMove(crop, all[n - 1]);
          else if (n === all.length + 1) keyMove(crop, "new");
          else status.textContent = `There is no bin ${n}: press ${all.length + 1} for a new bin.`;
          return;
        }
        if (["ArrowRight", "ArrowDown", "ArrowLeft", "ArrowUp"].includes(e.key)) {
          e.preventDefault();
          const list = targets();
          const step = e.key === "ArrowRight" || e.key === "ArrowDown" ? 1 : -1;
          if (!picking || picking.crop !== crop) {
            const here = crop.closest(".group-bin") || tray;
            const start = list.indexOf(here);
            picking = { crop, index: (start + step + list.length) % list.length };
          } else {
            picking.index = (picking.index + step + list.length) % list.length;
          }
          showPick();
          return;
        }
        if (e.key === "Enter" && picking && picking.crop === crop) {
          e.preventDefault();
          const target = targets()[picking.index];
          keyMove(crop, target === newBin ? "new" : target === tray ? "tray" : target);
          return;
        }
        if (e.key === "Escape" && picking) {
          e.preventDefault();
          stopPicking();
          status.textContent = "Cancelled.";
        }
      });
      crop.addEventListener("blur", () => {
        if (picking && picking.crop === crop) stopPicking();
      });
    }
  }

  // ------------------------------------------------------------------ submit
  if (form && answerField) {
    form.addEventListener("submit", (e) => {
      const left = trayCrops.querySelectorAll(".group-crop");
      tray.classList.toggle("missing", left.length > 0);
      if (left.length) {
        e.preventDefault();
        message.textContent = `Put every picture in a bin before submitting (${left.length} still in the tray).`;
        left[0].focus();
        return;
      }
      answerField.value = JSON.stringify(answer());
    });
  }

  restore();
  refresh();
  root.dataset.ready = "1"; // the page is interactive (tests wait for it)
}
