// The tile game page (/play/). Plays a session locally with engine.js — the same rules the
// server replays — and sends the moves to the server in batches (Proof of Play):
//   * at every match with an unknown tile, at every level end and "next", every 8 s while
//     moves wait, and when the page is hidden;
//   * a batch is {seed, start, actions, digest}: the unacknowledged actions from `start`
//     (the number the server has verified) and this page's digest after them;
//   * a batch holds no more than the session's move budget allows: the page keeps its own
//     copy of the server's token bucket (`move_budget`: at most `burst` actions, refilled
//     at `per_second`, `available` now) and waits for it to refill; a 429 too_fast keeps
//     the moves and sends them again later;
//   * on any other refusal (or a digest the server does not share) the page resyncs from
//     the server's verified state (GET /api/v1/game/sessions/{id}/).
// The board is a canvas drawn from the session's atlas; chains are drawn by dragging
// (pointer events: mouse, pen and touch) through adjacent tiles. Long-press or the
// Inspect toggle enlarges a tile. window.__game is a small hook for the browser tests.

import { adjacent, drawAtlasTile, roundRect } from "./canvas.js";

const root = document.getElementById("game");
const E = await import(root.dataset.engine);
const API = root.dataset.api;
const CSRF = root.dataset.csrf;

const $ = (id) => document.getElementById(id);
const canvas = $("board");
const ctx = canvas.getContext("2d");
const statusEl = $("status");

const BATCH = 6; // send at the latest after this many moves
const BOOSTER_DONE = {
  shuffle: "Shuffled: the same tiles, new places.",
  reload: "Reloaded: a fresh board.",
  remove: "Removed every tile of that type.",
};

const G = {
  session: null, // the session payload from the server
  state: null, // the local engine state
  codes: [],
  names: [],
  verified: 0, // actions the server has verified
  base: null, // the engine state after the verified actions
  retry: null, // timer of a batch waiting for the move budget
  tokens: 0, // this page's copy of the move budget (actions it may send now)
  tokensAt: 0, // when `tokens` was last brought up to date (seconds)
  pending: [], // actions played here that the server has not verified yet
  sending: false,
  serverTotal: 0,
  atlas: null,
  cell: 48, // CSS pixels per cell
  chain: [], // cell indices of the chain being dragged
  dragging: false,
  mode: "play", // play | inspect | remove
  anim: null, // {from: Map(cell -> start row offset), t0, ms}
  flash: null, // {cells, colour, t0}
  popups: [], // {x, y, text, t0}
  longPress: null,
  over: false,
};

// --- server ------------------------------------------------------------------------------

async function api(path, body, options = {}) {
  const init = {
    method: body === undefined ? "GET" : "POST",
    credentials: "same-origin",
    headers: { Accept: "application/json" },
    keepalive: Boolean(options.keepalive),
  };
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.headers["X-CSRFToken"] = CSRF;
    init.body = JSON.stringify(body);
  }
  const response = await fetch(API + path, init);
  let data = null;
  try {
    data = await response.json();
  } catch {
    data = { detail: `HTTP ${response.status}` };
  }
  return { ok: response.ok, status: response.status, data };
}

function setStatus(text, kind = "") {
  statusEl.textContent = text;
  statusEl.className = `status ${kind}`;
}

const PACE = 0.9; // refill the copy a little slower than the server does

function budget() {
  const b = (G.session && G.session.move_budget) || {};
  return { burst: Math.max(1, b.burst || 40), perSecond: b.per_second || 3 };
}

function refill() {
  const { burst, perSecond } = budget();
  const now = performance.now() / 1000;
  G.tokens = Math.min(burst, G.tokens + perSecond * PACE * Math.max(0, now - G.tokensAt));
  G.tokensAt = now;
}

function later(seconds) {
  if (G.retry) return;
  G.retry = setTimeout(() => {
    G.retry = null;
    flush();
  }, Math.max(500, seconds * 1000));
}

async function flush(options = {}) {
  if (G.sending || !G.session || G.pending.length === 0) return;
  const { burst, perSecond } = budget();
  refill();
  const room = Math.min(burst, Math.floor(G.tokens));
  if (room < 1) {
    setStatus(`${G.pending.length} moves waiting…`);
    later((1 - G.tokens) / (perSecond * PACE));
    return;
  }
  G.sending = true;
  const batch = G.pending.slice(0, room);
  // the state after this batch (a copy: moves played while it is on its way change G.state)
  const after =
    batch.length === G.pending.length
      ? E.copyState(G.state)
      : E.replay(G.session.seed, G.codes, batch, G.session.start_level, G.base)[0];
  const body = { seed: G.session.seed, start: G.verified, actions: batch, digest: E.digest(after) };
  setStatus(`Verifying ${batch.length} move${batch.length === 1 ? "" : "s"}…`);
  try {
    const res = await api(`sessions/${G.session.id}/moves/`, body, options);
    if (res.ok) {
      G.pending.splice(0, batch.length);
      G.base = E.copyState(after);
      // spent; what refilled while the request ran is not counted (the server's bucket
      // restarts when it records the batch)
      G.tokens -= batch.length;
      G.tokensAt = performance.now() / 1000;
      G.verified = res.data.actions_verified;
      G.serverTotal = res.data.total;
      G.session.status = res.data.status;
      $("hud-verified").textContent = res.data.total;
      $("overlay-verified").textContent = `Verified by the server: ${res.data.total} points, ${res.data.xp} XP this game.`;
      setStatus(G.pending.length ? `${G.pending.length} moves waiting…` : "All moves verified ✓", "ok");
      if (G.pending.length) {
        later(Math.max(0, Math.min(G.pending.length, burst) - G.tokens) / (perSecond * PACE));
      }
    } else if (res.status === 429 && res.data && res.data.code === "too_fast") {
      setStatus(`${G.pending.length} moves waiting…`);
      G.tokens = 0;
      G.tokensAt = performance.now() / 1000;
      later(batch.length / (perSecond * PACE));
    } else if (res.status >= 400 && res.status < 500) {
      await resync(res.data.detail || "The server refused these moves.");
    } else {
      setStatus("The server is not answering; your moves will be sent again.", "err");
    }
  } catch {
    setStatus("Offline? Your moves will be sent again.", "err");
  } finally {
    G.sending = false;
  }
  if (G.pending.length && !options.keepalive) {
    const last = G.pending[G.pending.length - 1];
    if (last.type === "next" || G.state.phase !== E.PLAYING) flush();
  }
}

async function resync(reason) {
  const res = await api(`sessions/${G.session.id}/`);
  if (!res.ok) {
    setStatus("This game is no longer available.", "err");
    return;
  }
  adopt(res.data);
  setStatus(`${reason} The board was restored to the last verified state.`, "err");
}

// Take the server's verified session as the truth.
function adopt(payload) {
  G.session = payload;
  [G.codes, G.names] = E.encodeTiles(payload.tiles);
  G.state = E.stateFromJson(JSON.stringify(payload.state));
  G.base = E.copyState(G.state);
  G.tokens = payload.move_budget ? payload.move_budget.available : 0;
  G.tokensAt = performance.now() / 1000;
  G.verified = payload.actions_verified;
  G.pending = [];
  G.serverTotal = payload.total;
  G.chain = [];
  G.anim = null;
  $("hud-verified").textContent = payload.total;
  if (E.digest(G.state) !== payload.digest) setStatus("Engine mismatch with the server.", "err");
  renderAttributes();
  refresh();
  if (payload.status !== "active") {
    showOverlay("Game over", `This game has ended with ${payload.total} points.`, "New game", newGame);
  } else if (G.state.phase === E.CLEARED) {
    levelClearedOverlay();
  } else {
    hideOverlay();
  }
}

async function loadAtlas(url) {
  const img = new Image();
  img.src = url;
  await img.decode();
  return img;
}

async function start(session) {
  G.atlas = await loadAtlas(session.atlas.url);
  adopt(session);
  setStatus(session.level_info.training ? "Training level: every tile is known." : "Good luck!");
}

async function newGame() {
  hideOverlay();
  setStatus("Dealing a new game…");
  const body = root.dataset.group ? { attribute_group: root.dataset.group } : {};
  const res = await api("sessions/", body);
  if (!res.ok) {
    setStatus(res.data.detail || "No game can be started right now.", "err");
    showOverlay("No game yet", res.data.detail || "No game can be started right now.", "Try again", newGame);
    return;
  }
  await start(res.data);
}

async function boot() {
  const list = await api("sessions/?status=active");
  if (list.ok && list.data.results && list.data.results.length) {
    const res = await api(`sessions/${list.data.results[0].id}/`);
    if (res.ok) {
      await start(res.data);
      return;
    }
  }
  await newGame();
}

// --- playing -----------------------------------------------------------------------------

function play(action) {
  if (!G.state || G.session.status !== "active") return null;
  let result;
  try {
    result = E.apply(G.state, action);
  } catch (err) {
    setStatus(`Not possible: ${err.detail || err.code || err}`, "err");
    return null;
  }
  G.pending.push(action);
  animate(result);
  const ev = result.events;
  if (action.type === "booster") {
    setStatus(BOOSTER_DONE[action.name] || "");
  } else if (result.kind === "clear") {
    popup(result.cells[result.cells.length - 1], `+${result.points}`);
    if (statusEl.classList.contains("err")) setStatus(""); // the last mistake is no longer news
  } else if (result.kind === "error") {
    G.flash = { cells: action.cells.map(([c, r]) => r * E.COLS + c), colour: "#e04848", t0: performance.now() };
    const names = { no_known: "no known tile", too_many_unknown: "more than one new image", mixed_attributes: "they do not share one attribute" };
    setStatus(`Not a match: ${names[result.reason] || result.reason}.`, "err");
  }
  refresh();
  if (ev.includes("level_cleared")) levelClearedOverlay();
  if (ev.includes("level_lost")) {
    showOverlay("Game over", `Too many errors on level ${G.state.level}. Total: ${G.state.total} points.`, "New game", newGame);
  }
  const due = result.match || action.type === "next" || G.pending.length >= BATCH;
  if (due || ev.includes("level_cleared") || ev.includes("level_lost")) flush();
  return result;
}

function levelClearedOverlay() {
  const next = E.levelInfo(G.state.level + 1);
  const unlocked = Object.keys(next.boosters).filter((b) => !(b in E.levelInfo(G.state.level).boosters));
  let text = `Next: level ${next.level}, target ${next.target}, ${next.error_limit} errors allowed.`;
  if (unlocked.length) text += ` New booster: ${unlocked.join(", ")}!`;
  if (E.levelInfo(G.state.level).training && !next.training) text += " From now on new images appear.";
  showOverlay(`Level ${G.state.level} cleared!`, text, "Next level", () => {
    hideOverlay();
    play({ type: "next" });
  });
}

function showOverlay(title, text, button, onClick) {
  $("overlay-title").textContent = title;
  $("overlay-text").textContent = text;
  const btn = $("overlay-button");
  btn.textContent = button;
  btn.onclick = onClick;
  $("overlay").hidden = false;
}

function hideOverlay() {
  $("overlay").hidden = true;
}

// --- HUD ---------------------------------------------------------------------------------

function refresh() {
  const s = G.state;
  const info = E.levelInfo(s.level);
  $("hud-level").textContent = s.level + (info.training ? " (training)" : "");
  $("hud-score").textContent = s.score;
  $("hud-target").textContent = info.target;
  $("hud-progress").style.width = `${Math.min(100, (100 * s.score) / info.target)}%`;
  $("hud-errors").textContent = Math.max(0, info.error_limit - s.errors);
  $("hud-total").textContent = s.total;
  for (const btn of document.querySelectorAll(".booster")) {
    const name = btn.dataset.booster;
    const [unlock, uses, cost] = E.BOOSTERS[name];
    const left = uses - (s.used[name] || 0);
    const usable = s.level >= unlock && left > 0 && s.score >= cost && s.phase === E.PLAYING && G.session.status === "active";
    btn.disabled = !usable;
    btn.querySelector("span").textContent = s.level < unlock ? `from level ${unlock}` : `×${left}${cost ? ` · ${cost} pts` : ""}`;
    btn.classList.toggle("active", G.mode === "remove" && name === "remove");
  }
  root.classList.toggle("inspecting", G.mode === "inspect");
  root.classList.toggle("removing", G.mode === "remove");
  draw();
}

function renderAttributes() {
  const list = $("attributes");
  list.replaceChildren();
  G.names.forEach((name, code) => {
    const li = document.createElement("li");
    const tile = G.codes.indexOf(code);
    const c = document.createElement("canvas");
    c.width = c.height = 60;
    drawTileImage(c.getContext("2d"), tile, 0, 0, 60);
    li.append(c, document.createTextNode(name));
    list.append(li);
  });
}

// --- drawing -----------------------------------------------------------------------------

function layout() {
  const wrap = $("board-wrap");
  const avail = Math.min(wrap.parentElement.clientWidth, 620);
  const top = wrap.getBoundingClientRect().top + window.scrollY;
  const byHeight = Math.max(320, window.innerHeight - top - 12) * (E.COLS / E.ROWS);
  const width = Math.max(240, Math.min(avail, byHeight));
  G.cell = Math.floor(width / E.COLS);
  const dpr = window.devicePixelRatio || 1;
  canvas.style.width = `${G.cell * E.COLS}px`;
  canvas.style.height = `${G.cell * E.ROWS}px`;
  canvas.width = Math.round(G.cell * E.COLS * dpr);
  canvas.height = Math.round(G.cell * E.ROWS * dpr);
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  draw();
}

function drawTileImage(g, tile, x, y, size) {
  if (G.atlas) drawAtlasTile(g, G.atlas, G.session.atlas, tile, x, y, size);
}

function centre(i) {
  return [(i % E.COLS + 0.5) * G.cell, (Math.floor(i / E.COLS) + 0.5) * G.cell];
}

function draw() {
  if (!G.state) return;
  const now = performance.now();
  const cs = G.cell;
  const gap = 3;
  ctx.clearRect(0, 0, cs * E.COLS, cs * E.ROWS);
  let progress = 1;
  if (G.anim) {
    progress = Math.min(1, (now - G.anim.t0) / G.anim.ms);
    if (progress >= 1) G.anim = null;
  }
  const ease = 1 - (1 - progress) ** 3;
  const inChain = new Set(G.chain);
  for (let i = 0; i < E.CELLS; i++) {
    const tile = G.state.board[i];
    let [x, y] = [(i % E.COLS) * cs, Math.floor(i / E.COLS) * cs];
    let alpha = 1;
    if (G.anim) {
      const from = G.anim.from.get(i);
      if (from === undefined) alpha = ease;
      else y += from * cs * (1 - ease);
    }
    ctx.save();
    ctx.globalAlpha = alpha;
    roundRect(ctx, x + gap / 2, y + gap / 2, cs - gap, cs - gap, cs * 0.14);
    ctx.fillStyle = "#fff";
    ctx.fill();
    ctx.clip();
    drawTileImage(ctx, tile, x + gap / 2, y + gap / 2, cs - gap);
    if (inChain.has(i)) {
      ctx.fillStyle = "rgba(224, 122, 47, .28)";
      ctx.fill();
    }
    ctx.restore();
    if (inChain.has(i)) {
      ctx.lineWidth = 3;
      ctx.strokeStyle = "#e07a2f";
      roundRect(ctx, x + gap / 2 + 1, y + gap / 2 + 1, cs - gap - 2, cs - gap - 2, cs * 0.14);
      ctx.stroke();
    }
  }
  if (G.flash) {
    const t = (now - G.flash.t0) / 450;
    if (t >= 1) G.flash = null;
    else {
      for (const i of G.flash.cells) {
        const [x, y] = [(i % E.COLS) * cs, Math.floor(i / E.COLS) * cs];
        ctx.fillStyle = `rgba(224, 72, 72, ${0.45 * (1 - t)})`;
        roundRect(ctx, x + 1.5, y + 1.5, cs - 3, cs - 3, cs * 0.14);
        ctx.fill();
      }
    }
  }
  if (G.chain.length > 1) {
    ctx.lineWidth = Math.max(4, cs * 0.12);
    ctx.lineCap = ctx.lineJoin = "round";
    ctx.strokeStyle = "rgba(224, 122, 47, .85)";
    ctx.beginPath();
    G.chain.forEach((i, k) => {
      const [x, y] = centre(i);
      if (k === 0) ctx.moveTo(x, y);
      else ctx.lineTo(x, y);
    });
    ctx.stroke();
    const [x, y] = centre(G.chain[0]);
    ctx.fillStyle = "#e07a2f";
    ctx.beginPath();
    ctx.arc(x, y, cs * 0.1, 0, 2 * Math.PI);
    ctx.fill();
  }
  G.popups = G.popups.filter((p) => now - p.t0 < 900);
  for (const p of G.popups) {
    const t = (now - p.t0) / 900;
    ctx.font = `700 ${Math.round(cs * 0.42)}px system-ui, sans-serif`;
    ctx.textAlign = "center";
    ctx.fillStyle = `rgba(255, 255, 255, ${1 - t})`;
    ctx.strokeStyle = `rgba(30, 40, 70, ${1 - t})`;
    ctx.lineWidth = 4;
    ctx.strokeText(p.text, p.x, p.y - t * cs);
    ctx.fillText(p.text, p.x, p.y - t * cs);
  }
  if (G.anim || G.flash || G.popups.length) requestAnimationFrame(draw);
}

// Where each tile of the new board came from (rows above its cell), for the fall; a board
// that changed otherwise (next level, shuffle, reload, automatic reshuffle) fades in.
function animate(result) {
  if (result.kind === "error") return;
  const cleared = new Set(result.cells.map(([c, r]) => r * E.COLS + c));
  const settled = !result.events.some((e) => ["reshuffled", "regenerated", "repaired"].includes(e));
  const from = new Map();
  if (cleared.size && settled) {
    for (let c = 0; c < E.COLS; c++) {
      const kept = [];
      for (let r = 0; r < E.ROWS; r++) if (!cleared.has(r * E.COLS + c)) kept.push(r);
      const gapRows = E.ROWS - kept.length;
      kept.forEach((oldRow, j) => from.set((gapRows + j) * E.COLS + c, oldRow - (gapRows + j)));
      for (let r = 0; r < gapRows; r++) from.set(r * E.COLS + c, -gapRows);
    }
  }
  G.anim = { from, t0: performance.now(), ms: from.size ? 260 : 320 };
  requestAnimationFrame(draw);
}

function popup(cell, text) {
  const i = cell[1] * E.COLS + cell[0];
  const [x, y] = centre(i);
  G.popups.push({ x, y, text, t0: performance.now() });
}

// --- input -------------------------------------------------------------------------------

function cellAt(event, strict) {
  const rect = canvas.getBoundingClientRect();
  const x = (event.clientX - rect.left) / G.cell;
  const y = (event.clientY - rect.top) / G.cell;
  const c = Math.floor(x);
  const r = Math.floor(y);
  if (c < 0 || c >= E.COLS || r < 0 || r >= E.ROWS) return -1;
  // while dragging, a cell counts only near its centre, so diagonals are easy to hit
  if (strict && Math.hypot(x - c - 0.5, y - r - 0.5) > 0.42) return -1;
  return r * E.COLS + c;
}

canvas.addEventListener("pointerdown", (event) => {
  if (!G.state || !$("overlay").hidden || !$("inspector").hidden) return;
  const i = cellAt(event, false);
  if (i < 0) return;
  event.preventDefault();
  if (G.mode === "inspect") {
    inspect(i);
    return;
  }
  if (G.mode === "remove") {
    G.mode = "play";
    play({ type: "booster", name: "remove", tile: G.state.board[i] });
    refresh();
    return;
  }
  if (G.state.phase !== E.PLAYING || G.session.status !== "active") return;
  canvas.setPointerCapture(event.pointerId);
  G.dragging = true;
  G.chain = [i];
  clearTimeout(G.longPress);
  G.longPress = setTimeout(() => {
    if (G.dragging && G.chain.length === 1 && G.chain[0] === i) {
      G.dragging = false;
      G.chain = [];
      inspect(i);
    }
  }, 550);
  draw();
});

canvas.addEventListener("pointermove", (event) => {
  if (!G.dragging) return;
  const i = cellAt(event, true);
  if (i < 0) return;
  const last = G.chain[G.chain.length - 1];
  if (i === last) return;
  if (G.chain.length > 1 && i === G.chain[G.chain.length - 2]) {
    G.chain.pop(); // back along the path
  } else if (!G.chain.includes(i) && adjacent(i, last, E.COLS)) {
    G.chain.push(i);
  } else {
    return;
  }
  clearTimeout(G.longPress);
  draw();
});

function endDrag() {
  if (!G.dragging) return;
  G.dragging = false;
  clearTimeout(G.longPress);
  const chain = G.chain;
  G.chain = [];
  if (chain.length >= 3) {
    play({ type: "chain", cells: chain.map((i) => [i % E.COLS, Math.floor(i / E.COLS)]) });
  } else {
    draw();
  }
}

canvas.addEventListener("pointerup", endDrag);
canvas.addEventListener("pointercancel", () => {
  G.dragging = false;
  G.chain = [];
  draw();
});
canvas.addEventListener("contextmenu", (event) => event.preventDefault());

function inspect(i) {
  const tile = G.state.board[i];
  const c = $("inspector-canvas");
  const size = 320;
  c.width = c.height = size;
  const g = c.getContext("2d");
  g.imageSmoothingQuality = "high";
  g.fillStyle = "#fff";
  g.fillRect(0, 0, size, size);
  drawTileImage(g, tile, 0, 0, size);
  const code = G.codes[tile];
  // Names only while training (every tile is known then); later the image speaks alone.
  $("inspector-label").textContent = E.levelInfo(G.state.level).training && code >= 0 ? G.names[code] : "Which attribute is it?";
  $("inspector").hidden = false;
  $("inspector-close").focus(); // Enter or Escape closes it from the keyboard
}

$("inspector-close").addEventListener("click", () => {
  $("inspector").hidden = true;
});
$("inspector").addEventListener("click", (event) => {
  if (event.target === $("inspector")) $("inspector").hidden = true;
});

// Escape closes the enlarged tile, then leaves the inspect or remove mode.
document.addEventListener("keydown", (event) => {
  if (event.key !== "Escape") return;
  if (!$("inspector").hidden) {
    $("inspector").hidden = true;
  } else if (G.mode !== "play") {
    G.mode = "play";
    $("inspect-toggle").setAttribute("aria-pressed", "false");
    setStatus("");
    refresh();
  }
});

$("inspect-toggle").addEventListener("click", () => {
  G.mode = G.mode === "inspect" ? "play" : "inspect";
  $("inspect-toggle").setAttribute("aria-pressed", String(G.mode === "inspect"));
  refresh();
});

for (const btn of document.querySelectorAll(".booster")) {
  btn.addEventListener("click", () => {
    const name = btn.dataset.booster;
    if (name === "remove") {
      G.mode = G.mode === "remove" ? "play" : "remove";
      setStatus(G.mode === "remove" ? "Tap a tile: every tile like it is removed." : "");
      refresh();
      return;
    }
    play({ type: "booster", name });
  });
}

$("new-game").addEventListener("click", async () => {
  await flush();
  newGame();
});

window.addEventListener("resize", layout);
setInterval(() => flush(), 8000);
document.addEventListener("visibilitychange", () => {
  if (document.visibilityState === "hidden") flush({ keepalive: true });
});

// --- test hook ---------------------------------------------------------------------------

window.__game = {
  get state() {
    return G.state;
  },
  get sessionId() {
    return G.session && G.session.id;
  },
  get verifiedTotal() {
    return G.serverTotal;
  },
  validChains: (limit = 0) => E.validChains(G.state, limit),
  knownChains() {
    return E.validChains(G.state).filter((ch) => ch.every(([c, r]) => G.codes[G.state.board[r * E.COLS + c]] >= 0));
  },
  cellCentre(col, row) {
    const rect = canvas.getBoundingClientRect();
    return { x: rect.left + (col + 0.5) * G.cell, y: rect.top + (row + 0.5) * G.cell };
  },
  idle: () => Boolean(G.session) && !G.sending && G.pending.length === 0,
  flush: () => flush(),
};

layout();
boot().catch((err) => setStatus(`Could not start the game: ${err}`, "err"));
