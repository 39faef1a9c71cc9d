// The outline kind's task page: the picture in an SVG (image coordinates = the viewBox),
// zoom (wheel, buttons, two-finger pinch) and pan (drag the picture), a polygon tool (click
// or tap to add a corner, click the first corner to close, drag a corner to move it, undo,
// delete an outline), a name per outline and the "all done" checkbox. Mouse, pen and touch
// all arrive as pointer events. On submit the answer {polygons: [{name, points}], all_done}
// goes into the wrapper's #hit-answer as JSON; the server checks it again
// (hits/kinds/outline.py, crowdplatform/quality/geometry.py).

const COLOURS = ["#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#42d4f4", "#f032e6", "#9a6324"];
const SVG_NS = "http://www.w3.org/2000/svg";
const MAX_ZOOM = 20; // the view may shrink to 1/20 of the picture
const TAP_SLOP = 6; // screen pixels a tap may wander before it becomes a pan or a drag
const MAX_NAME = 60;

const root = typeof document === "undefined" ? null : document.getElementById("outline-kind");
if (root) init(root); // the pure helpers below are also imported by tests/js (no document)

// ------------------------------------------------------------------ geometry (pure)

export function area(points) {
  let s = 0;
  for (let i = 0; i < points.length; i += 1) {
    const [x1, y1] = points[i];
    const [x2, y2] = points[(i + 1) % points.length];
    s += x1 * y2 - x2 * y1;
  }
  return Math.abs(s) / 2;
}

function orient(p, q, r) {
  return Math.sign((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]));
}

function onSegment(p, q, r) {
  return (
    Math.min(p[0], q[0]) <= r[0] && r[0] <= Math.max(p[0], q[0]) &&
    Math.min(p[1], q[1]) <= r[1] && r[1] <= Math.max(p[1], q[1])
  );
}

function segmentsTouch(p1, p2, q1, q2) {
  const d1 = orient(p1, p2, q1);
  const d2 = orient(p1, p2, q2);
  const d3 = orient(q1, q2, p1);
  const d4 = orient(q1, q2, p2);
  if (d1 * d2 < 0 && d3 * d4 < 0) return true;
  return (
    (d1 === 0 && onSegment(p1, p2, q1)) || (d2 === 0 && onSegment(p1, p2, q2)) ||
    (d3 === 0 && onSegment(q1, q2, p1)) || (d4 === 0 && onSegment(q1, q2, p2))
  );
}

/** First pair [a, b] of non-adjacent edges that touch or cross (edge k: vertex k to k+1). */
export function firstCrossing(points) {
  const n = points.length;
  for (let a = 0; a < n; a += 1) {
    for (let b = a + 2; b < n; b += 1) {
      if (a === 0 && b === n - 1) continue;
      if (segmentsTouch(points[a], points[(a + 1) % n], points[b], points[(b + 1) % n])) return [a, b];
    }
  }
  return null;
}

/** What is wrong with one closed outline ("" when nothing), counting from 1 like the server. */
export function outlineProblem(points, minArea) {
  if (points.length < 3) return "needs at least 3 corners";
  const crossing = firstCrossing(points);
  if (crossing) {
    const n = points.length;
    const [a, b] = crossing;
    return `corner ${a + 1}: the edge from corner ${a + 1} to ${((a + 1) % n) + 1} crosses the edge from corner ${b + 1} to ${((b + 1) % n) + 1}`;
  }
  const s = area(points);
  if (s < minArea) return `is too small (${Math.round(s)} px², at least ${minArea} px² needed)`;
  return "";
}

const round2 = (v) => Math.round(v * 100) / 100;

/** "Outline 2, corner 3: ..." or "Outline 2 is too small ...". */
function describe(i, problem) {
  return `Outline ${i + 1}${problem.startsWith("corner") ? ", " : " "}${problem}`;
}

// ------------------------------------------------------------------ the page

function init(root) {
  const preview = root.dataset.preview === "1";
  const W = Number(root.dataset.width) || 1;
  const H = Number(root.dataset.height) || 1;
  const minArea = Number(root.dataset.minArea) || 0;
  const draftKey = root.dataset.draft || "";
  const form = root.closest("form");
  const answerField = document.getElementById("hit-answer");
  const stage = root.querySelector("#outline-stage");
  const svg = root.querySelector("#outline-svg");
  const oldLayer = root.querySelector("#outline-old");
  const shapeLayer = root.querySelector("#outline-shapes");
  const handleLayer = root.querySelector("#outline-handles");
  const list = root.querySelector("#outline-list");
  const empty = root.querySelector("#outline-empty");
  const allDone = root.querySelector("#outline-all-done");
  const message = root.querySelector("#outline-message");
  const zoomLabel = root.querySelector("#outline-zoom");
  const coarse = window.matchMedia?.("(pointer: coarse)").matches;

  // The SVG box keeps the picture's aspect ratio, so the viewBox maps onto it without
  // letterboxing: screen = box.left + (x - view.x) * box.width / view.w.
  svg.style.aspectRatio = `${W} / ${H}`;
  svg.style.width = `min(100%, calc(72vh * ${W / H}))`;

  let polygons = []; // {name, points: [[x, y]...], closed}
  let active = -1; // the outline being drawn (open), or -1
  let selected = -1;
  let view = { x: 0, y: 0, w: W, h: H };
  const history = [];

  drawOld();
  restore();
  render(true);

  // ---------------------------------------------------------------- state

  function snapshot() {
    return JSON.stringify({ polygons, active, selected });
  }

  function remember() {
    history.push(snapshot());
    if (history.length > 200) history.shift();
  }

  function undo() {
    if (!history.length) {
      say("Nothing to undo.");
      return;
    }
    const s = JSON.parse(history.pop());
    polygons = s.polygons;
    active = s.active;
    selected = s.selected;
    say("");
    render(true);
  }

  function say(text) {
    message.textContent = text;
  }

  function answer() {
    return {
      polygons: polygons
        .filter((p) => p.closed)
        .map((p) => ({ name: p.name.trim(), points: p.points.map(([x, y]) => [round2(x), round2(y)]) })),
      all_done: Boolean(allDone.checked),
    };
  }

  function problem() {
    const open = polygons.findIndex((p) => !p.closed);
    if (open >= 0) {
      return [`Outline ${open + 1} is not closed: click its first corner (or press Close outline), or undo it.`, null];
    }
    if (!polygons.length && !allDone.checked) {
      return ["Outline at least one object, or tick “All done” if nothing is left to outline.", stage];
    }
    for (let i = 0; i < polygons.length; i += 1) {
      const p = polygons[i];
      const bad = outlineProblem(p.points, minArea);
      if (bad) return [`${describe(i, bad)}.`, null];
      if (!p.name.trim()) return [`Type the name of outline ${i + 1}.`, nameInput(i)];
    }
    return null;
  }

  function saveDraft() {
    if (!draftKey || preview) return;
    try {
      sessionStorage.setItem(draftKey, JSON.stringify({ polygons, all_done: allDone.checked }));
    } catch {
      /* storage full or disabled: drafts are a convenience */
    }
  }

  function restore() {
    const saved = document.getElementById("outline-saved")?.textContent;
    for (const raw of [saved, answerField?.value, draftKey && sessionStorage.getItem(draftKey)]) {
      if (!raw) continue;
      try {
        const a = JSON.parse(raw);
        if (!Array.isArray(a.polygons)) continue;
        polygons = a.polygons
          .filter((p) => p && Array.isArray(p.points))
          .map((p) => ({
            name: typeof p.name === "string" ? p.name : "",
            points: p.points.map(([x, y]) => [Number(x), Number(y)]),
            closed: p.closed !== false,
          }));
        active = polygons.findIndex((p) => !p.closed);
        allDone.checked = Boolean(a.all_done);
        return;
      } catch {
        /* not JSON: ignore */
      }
    }
  }

  // ---------------------------------------------------------------- view

  function box() {
    return svg.getBoundingClientRect();
  }

  function toImage(clientX, clientY) {
    const b = box();
    const x = view.x + ((clientX - b.left) * view.w) / b.width;
    const y = view.y + ((clientY - b.top) * view.h) / b.height;
    return [Math.min(W, Math.max(0, x)), Math.min(H, Math.max(0, y))];
  }

  function setView(x, y, w) {
    w = Math.min(W, Math.max(W / MAX_ZOOM, w));
    const h = (w * H) / W;
    view = { x: Math.min(W - w, Math.max(0, x)), y: Math.min(H - h, Math.max(0, y)), w, h };
    svg.setAttribute("viewBox", `${view.x} ${view.y} ${view.w} ${view.h}`);
    zoomLabel.textContent = `${Math.round((100 * W) / view.w)} %`;
    drawHandles();
  }

  /** Zoom by ``factor`` keeping the picture point under (clientX, clientY) in place. */
  function zoomAt(clientX, clientY, factor) {
    const b = box();
    const fx = (clientX - b.left) / b.width;
    const fy = (clientY - b.top) / b.height;
    const ix = view.x + fx * view.w;
    const iy = view.y + fy * view.h;
    const w = Math.min(W, Math.max(W / MAX_ZOOM, view.w / factor));
    setView(ix - fx * w, iy - fy * ((w * H) / W), w);
  }

  function zoomCentre(factor) {
    const b = box();
    zoomAt(b.left + b.width / 2, b.top + b.height / 2, factor);
  }

  // ---------------------------------------------------------------- drawing

  function el(name, attrs) {
    const node = document.createElementNS(SVG_NS, name);
    for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, String(v));
    return node;
  }

  function pointsAttr(points) {
    return points.map(([x, y]) => `${x},${y}`).join(" ");
  }

  function drawOld() {
    let old = [];
    try {
      old = JSON.parse(document.getElementById("outline-so-far")?.textContent || "[]") || [];
    } catch {
      old = [];
    }
    for (const o of old) {
      const shape = el("polygon", { points: pointsAttr(o.points), class: "outline-old-shape" });
      const title = el("title", {});
      title.textContent = `already outlined: ${o.name}`;
      shape.append(title);
      oldLayer.append(shape);
    }
  }

  function drawShapes() {
    shapeLayer.replaceChildren();
    polygons.forEach((p, i) => {
      const colour = COLOURS[i % COLOURS.length];
      const attrs = { points: pointsAttr(p.points), stroke: colour, "data-index": i };
      const shape = p.closed
        ? el("polygon", { ...attrs, fill: colour, class: `outline-shape${i === selected ? " selected" : ""}` })
        : el("polyline", { ...attrs, fill: "none", class: "outline-shape open" });
      shapeLayer.append(shape);
    });
  }

  function drawHandles() {
    handleLayer.replaceChildren();
    if (preview) return;
    const scale = box().width / view.w || 1; // screen pixels per picture pixel
    const r = (coarse ? 13 : 7) / scale;
    polygons.forEach((p, i) => {
      const colour = COLOURS[i % COLOURS.length];
      p.points.forEach(([x, y], j) => {
        const closer = i === active && j === 0 && p.points.length >= 3;
        handleLayer.append(
          el("circle", {
            cx: x,
            cy: y,
            r: closer ? r * 1.5 : r,
            class: `outline-handle${closer ? " closer" : ""}`,
            stroke: colour,
            "data-polygon": i,
            "data-vertex": j,
          }),
        );
      });
    });
  }

  function nameInput(i) {
    return list.querySelector(`.outline-name[data-index='${i}']`);
  }

  function drawList() {
    list.replaceChildren();
    polygons.forEach((p, i) => {
      const li = document.createElement("li");
      li.className = `outline-item${i === selected ? " selected" : ""}${p.closed ? "" : " open"}`;
      li.dataset.index = String(i);
      const swatch = document.createElement("span");
      swatch.className = "outline-swatch";
      swatch.style.background = COLOURS[i % COLOURS.length];
      const label = document.createElement("label");
      label.className = "outline-item-label";
      label.htmlFor = `outline-name-${i}`;
      label.textContent = `Outline ${i + 1}`;
      const input = document.createElement("input");
      input.type = "text";
      input.id = `outline-name-${i}`;
      input.className = "outline-name";
      input.dataset.index = String(i);
      input.maxLength = MAX_NAME;
      input.placeholder = "name of the object";
      input.autocomplete = "off";
      input.value = p.name;
      input.disabled = preview;
      input.setAttribute("aria-required", "true");
      const info = document.createElement("span");
      info.className = "outline-info muted";
      info.textContent = p.closed ? `${p.points.length} corners` : `drawing: ${p.points.length} corner${p.points.length === 1 ? "" : "s"}`;
      const del = document.createElement("button");
      del.type = "button";
      del.className = "button secondary outline-delete";
      del.dataset.index = String(i);
      del.textContent = "Delete";
      del.setAttribute("aria-label", `Delete outline ${i + 1}`);
      del.disabled = preview;
      li.append(swatch, label, input, info, del);
      list.append(li);
    });
    empty.hidden = polygons.length > 0;
  }

  function render(structure = false) {
    drawShapes();
    drawHandles();
    if (structure || list.children.length !== polygons.length) drawList();
    else {
      polygons.forEach((p, i) => {
        const info = list.children[i]?.querySelector(".outline-info");
        if (info) info.textContent = p.closed ? `${p.points.length} corners` : `drawing: ${p.points.length} corner${p.points.length === 1 ? "" : "s"}`;
      });
    }
    root.querySelector("#outline-close").disabled = preview || active < 0 || polygons[active].points.length < 3;
    root.querySelector("#outline-undo").disabled = preview || !history.length;
    saveDraft();
  }

  // ---------------------------------------------------------------- edits

  function addVertex(point) {
    if (active < 0) {
      remember();
      polygons.push({ name: "", points: [point], closed: false });
      active = polygons.length - 1;
      selected = active;
      say("Outline started: click the next corner.");
      render(true);
      return;
    }
    const pts = polygons[active].points;
    const last = pts[pts.length - 1];
    if (last && last[0] === point[0] && last[1] === point[1]) return;
    remember();
    pts.push(point);
    say(pts.length >= 3 ? "Click the first corner (the big circle) to close the outline." : "");
    render();
  }

  function closeActive() {
    if (active < 0) return;
    const p = polygons[active];
    if (p.points.length < 3) {
      say("An outline needs at least 3 corners.");
      return;
    }
    const bad = outlineProblem(p.points, minArea);
    if (bad) {
      say(`Cannot close: ${describe(active, bad)}. Undo or move a corner.`);
      return;
    }
    remember();
    p.closed = true;
    const index = active;
    active = -1;
    selected = index;
    render(true);
    say(`Outline ${index + 1} closed: type the object's name.`);
    nameInput(index)?.focus({ preventScroll: true });
  }

  function deletePolygon(i) {
    if (i < 0 || i >= polygons.length) return;
    remember();
    polygons.splice(i, 1);
    if (active === i) active = -1;
    else if (active > i) active -= 1;
    selected = -1;
    say(`Outline ${i + 1} deleted.`);
    render(true);
  }

  // ---------------------------------------------------------------- pointers

  const pointers = new Map(); // pointerId -> {x, y} (client coordinates)
  let gesture = null;

  function pinchState() {
    const [a, b] = [...pointers.values()];
    return { d: Math.hypot(a.x - b.x, a.y - b.y) || 1, mx: (a.x + b.x) / 2, my: (a.y + b.y) / 2 };
  }

  function onDown(e) {
    if (preview || (e.pointerType === "mouse" && e.button !== 0)) return;
    e.preventDefault();
    stage.focus({ preventScroll: true });
    try {
      svg.setPointerCapture(e.pointerId);
    } catch {
      /* synthetic pointers may not be capturable */
    }
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY });
    if (pointers.size === 2) {
      const s = pinchState();
      const b = box();
      const fx = (s.mx - b.left) / b.width;
      const fy = (s.my - b.top) / b.height;
      if (gesture?.type === "vertex" && gesture.moved) history.push(gesture.before);
      if (gesture?.type === "vertex") restoreDrag(gesture);
      gesture = { type: "pinch", d0: s.d, w0: view.w, ix: view.x + fx * view.w, iy: view.y + fy * view.h };
      return;
    }
    if (pointers.size > 2) return;
    const handle = e.target.closest?.(".outline-handle");
    const start = { x: e.clientX, y: e.clientY };
    if (handle) {
      const i = Number(handle.dataset.polygon);
      const j = Number(handle.dataset.vertex);
      gesture = { type: "vertex", i, j, start, moved: false, before: snapshot(), from: [...polygons[i].points[j]] };
    } else {
      gesture = { type: "tap", start, moved: false, view0: { ...view } };
    }
  }

  function restoreDrag(g) {
    polygons[g.i].points[g.j] = g.from;
  }

  function onMove(e) {
    if (!pointers.has(e.pointerId)) return;
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY });
    if (!gesture) return;
    if (gesture.type === "pinch") {
      if (pointers.size < 2) return;
      const s = pinchState();
      const b = box();
      const w = Math.min(W, Math.max(W / MAX_ZOOM, (gesture.w0 * gesture.d0) / s.d));
      const fx = (s.mx - b.left) / b.width;
      const fy = (s.my - b.top) / b.height;
      setView(gesture.ix - fx * w, gesture.iy - fy * ((w * H) / W), w);
      return;
    }
    const far = Math.hypot(e.clientX - gesture.start.x, e.clientY - gesture.start.y) > TAP_SLOP;
    if (gesture.type === "vertex") {
      if (!gesture.moved && !far) return;
      gesture.moved = true;
      polygons[gesture.i].points[gesture.j] = toImage(e.clientX, e.clientY);
      render();
    } else if (gesture.type === "tap" || gesture.type === "pan") {
      if (gesture.type === "tap" && !far) return;
      gesture.type = "pan";
      const b = box();
      const dx = ((e.clientX - gesture.start.x) * gesture.view0.w) / b.width;
      const dy = ((e.clientY - gesture.start.y) * gesture.view0.h) / b.height;
      setView(gesture.view0.x - dx, gesture.view0.y - dy, gesture.view0.w);
    }
  }

  function onUp(e, cancelled = false) {
    if (!pointers.has(e.pointerId)) return;
    pointers.delete(e.pointerId);
    const g = gesture;
    if (!g) return;
    if (g.type === "pinch") {
      if (pointers.size === 0) gesture = null;
      else gesture = { type: "done" }; // the other finger lifts next; it does nothing
      return;
    }
    if (pointers.size === 0) gesture = null;
    if (cancelled) {
      if (g.type === "vertex" && g.moved) restoreDrag(g);
      render();
      return;
    }
    if (g.type === "tap") addVertex(toImage(e.clientX, e.clientY));
    else if (g.type === "vertex") {
      if (g.moved) {
        const p = polygons[g.i];
        if (p.closed && outlineProblem(p.points, minArea)) {
          restoreDrag(g);
          say(`That move would make outline ${g.i + 1} cross itself; the corner went back.`);
        } else {
          history.push(g.before);
          say("");
        }
        render();
      } else if (g.i === active && g.j === 0 && polygons[g.i].points.length >= 3) {
        closeActive();
      } else if (g.i === active) {
        say("Click the first corner (the big circle) to close the outline.");
      } else {
        selected = g.i;
        render(true);
      }
    }
  }

  if (!preview) {
    svg.addEventListener("pointerdown", onDown);
    svg.addEventListener("pointermove", onMove);
    svg.addEventListener("pointerup", (e) => onUp(e));
    svg.addEventListener("pointercancel", (e) => onUp(e, true));
    svg.addEventListener(
      "wheel",
      (e) => {
        e.preventDefault();
        zoomAt(e.clientX, e.clientY, e.deltaY < 0 ? 1.25 : 1 / 1.25);
      },
      { passive: false },
    );
    stage.addEventListener("keydown", (e) => {
      if ((e.ctrlKey || e.metaKey) && e.key.toLowerCase() === "z") undo();
      else if (e.key === "Enter") closeActive();
      else if (e.key === "+" || e.key === "=") zoomCentre(1.25);
      else if (e.key === "-") zoomCentre(1 / 1.25);
      else if (e.key === "Escape" && active >= 0) deletePolygon(active);
      else return;
      e.preventDefault();
    });
    root.querySelector("#outline-zoom-in").addEventListener("click", () => zoomCentre(1.5));
    root.querySelector("#outline-zoom-out").addEventListener("click", () => zoomCentre(1 / 1.5));
    root.querySelector("#outline-fit").addEventListener("click", () => setView(0, 0, W));
    root.querySelector("#outline-undo").addEventListener("click", undo);
    root.querySelector("#outline-close").addEventListener("click", closeActive);
    list.addEventListener("click", (e) => {
      const del = e.target.closest(".outline-delete");
      if (del) deletePolygon(Number(del.dataset.index));
    });
    list.addEventListener("input", (e) => {
      const input = e.target.closest(".outline-name");
      if (!input) return;
      polygons[Number(input.dataset.index)].name = input.value;
      say("");
      saveDraft();
    });
    list.addEventListener("focusin", (e) => {
      const item = e.target.closest(".outline-item");
      if (!item || Number(item.dataset.index) === selected) return;
      selected = Number(item.dataset.index);
      drawShapes();
      for (const li of list.children) li.classList.toggle("selected", Number(li.dataset.index) === selected);
    });
    allDone.addEventListener("change", () => {
      say("");
      saveDraft();
    });
    window.addEventListener("resize", () => drawHandles());
  }

  if (form && answerField && !preview) {
    form.addEventListener("submit", (e) => {
      const p = problem();
      if (p) {
        e.preventDefault();
        say(p[0]);
        p[1]?.focus();
        return;
      }
      answerField.value = JSON.stringify(answer());
    });
  }
  setView(0, 0, W);
  root.dataset.ready = "1"; // the page is interactive (tests wait for it)
}
