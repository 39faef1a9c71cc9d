// @ts-check
// The tile game page (/play/): plays a session locally with engine.js -- the same rules the
// server replays -- and wires the parts together:
//   game/net.js    Proof of Play: moves sent in batches, resync on a refusal;
//   game/board.js  the canvas board, its animations and the new-image badges;
//   game/input.js  pointer dragging, long press and keyboard play on the board;
// and here: the HUD, the overlays (level cleared, game over, "end this game?"), boosters,
// the inspect and remove modes, sound, the player's record. Batches go at every match with
// an unknown tile, at every level end and "next", after BATCH moves, every 8 s while moves
// wait, and when the page is hidden. window.__game is a small hook for the browser tests.

import { drawAtlasTile } from "./canvas.js";
import { BoardView } from "./game/board.js";
import { BoardInput } from "./game/input.js";
import { MoveSender } from "./game/net.js";

/** @param {string} id */
const $ = (id) => /** @type {HTMLElement} */ (document.getElementById(id));

const root = $("game");
/** @type {any} */
const E = await import(/** @type {string} */ (root.dataset.engine));

const BATCH = 6; // send at the latest after this many moves
const BOOSTER_DONE = {
  shuffle: "Shuffled: the same tiles, new places.",
  reload: "Reloaded: a fresh board.",
  remove: "Removed every tile of that type.",
};
const ERROR_TEXT = {
  no_known: "no known tile in the chain",
  too_many_unknown: "a chain may hold only one new image (?)",
  mixed_attributes: "the tiles do not share one attribute",
};

const G = {
  /** @type {any} */ session: null,
  /** @type {any} */ state: null,
  /** @type {number[]} */ codes: [],
  /** @type {string[]} */ names: [],
  /** @type {HTMLImageElement | null} */ atlas: null,
  mode: "play", // play | inspect | remove
  sound: false,
};

const statusEl = $("status");
let told = 0; // when the player was last told something about their own move
/** @param {string} text @param {string} [kind] */
function setStatus(text, kind = "") {
  statusEl.textContent = text;
  statusEl.className = `status ${kind}`;
  told = performance.now();
}

const view = new BoardView(/** @type {HTMLCanvasElement} */ ($("board")), { cols: E.COLS, rows: E.ROWS });
const sender = new MoveSender({
  fetch: (...args) => fetch(...args),
  api: /** @type {string} */ (root.dataset.api),
  csrf: /** @type {string} */ (root.dataset.csrf),
  onStatus: (text, kind) => {
    // what the player just did stays on screen a while (a mistake until the next move);
    // verification news does not push it away, trouble does
    const fresh = performance.now() - told < 3000;
    if (kind === "err" || (!statusEl.classList.contains("err") && !fresh)) {
      statusEl.textContent = text;
      statusEl.className = `status ${kind}`;
    }
  },
  onVerified: (data) => {
    $("hud-verified").textContent = data.total;
    $("overlay-verified").textContent = `Verified by the server: ${data.total} points, ${data.xp} XP this game.`;
    $("player-level").textContent = data.player_level;
    $("player-xp").textContent = data.player_xp;
  },
  onResync: (session, reason) => {
    adopt(session);
    setStatus(`${reason} The board was restored to the last verified state.`, "err");
  },
  onGone: () => setStatus("This game is no longer available.", "err"),
});

// --- the session ---------------------------------------------------------------------------

/** @param {string} url */
async function loadAtlas(url) {
  const img = new Image();
  img.src = url;
  await img.decode();
  return img;
}

/**
 * The state after the first `n` moves waiting for the server: the current one when all of
 * them go, else replayed from the verified state (a batch the move budget cut short).
 * @param {number} n
 */
function stateAfter(n) {
  const pending = sender.pending;
  const state =
    n === pending.length
      ? E.copyState(G.state)
      : E.replay(G.session.seed, G.codes, pending.slice(0, n), G.session.start_level, sender.base)[0];
  return { digest: E.digest(state), state };
}

/** Take the server's verified session as the truth. @param {any} payload */
function adopt(payload) {
  G.session = payload;
  [G.codes, G.names] = E.encodeTiles(payload.tiles);
  G.state = E.stateFromJson(JSON.stringify(payload.state));
  sender.adopt(payload, stateAfter, E.copyState(G.state));
  input.setChain([]);
  view.anim = null;
  view.set({ state: G.state, codes: G.codes, atlas: payload.atlas, image: G.atlas });
  $("hud-verified").textContent = payload.total;
  if (E.digest(G.state) !== payload.digest) setStatus("Engine mismatch with the server.", "err");
  renderAttributes();
  refresh();
  if (payload.status !== "active") gameOverOverlay(`This game has ended with ${payload.total} points.`);
  else if (G.state.phase === E.CLEARED) levelClearedOverlay();
  else hideOverlay();
}

/** @param {any} session */
async function start(session) {
  G.atlas = await loadAtlas(session.atlas.url);
  adopt(session);
  setStatus(session.level_info.training ? "Training level: every tile is known." : "Good luck!");
  layout();
  bringIntoView();
  if (!performance.getEntriesByName("first-board").length) performance.mark("first-board"); // bench/bench_play_load.py
}

async function newGame() {
  hideOverlay();
  setStatus("Dealing a new game…");
  const body = root.dataset.group ? { attribute_group: root.dataset.group } : {};
  const res = await sender.api("sessions/", body);
  if (!res.ok) {
    const why = res.data.detail || "No game can be started right now.";
    setStatus(why, "err");
    showOverlay("No game yet", why, "Try again", newGame);
    return;
  }
  await start(res.data);
}

async function boot() {
  // the page brings the active session (tilegame/views.py): no round trip before the board
  const embedded = document.getElementById("game-session");
  if (embedded) {
    await start(JSON.parse(/** @type {string} */ (embedded.textContent)));
    return;
  }
  const list = await sender.api("sessions/?status=active");
  if (list.ok && list.data.results && list.data.results.length) {
    const res = await sender.api(`sessions/${list.data.results[0].id}/`);
    if (res.ok) {
      await start(res.data);
      return;
    }
  }
  await newGame();
}

const playing = () => Boolean(G.state) && G.session.status === "active" && G.state.phase === E.PLAYING;

// --- playing ---------------------------------------------------------------------------------

/** @param {any} action */
function play(action) {
  if (!G.state || G.session.status !== "active") return null;
  const before = G.state.board.slice();
  const errorsBefore = G.state.errors;
  let result;
  try {
    result = E.apply(G.state, action);
  } catch (err) {
    const e = /** @type {any} */ (err);
    setStatus(`Not possible: ${e.detail || e.code || e}`, "err");
    return null;
  }
  sender.push(action);
  view.animate(result, before);
  const ev = result.events;
  if (action.type === "booster") {
    setStatus(BOOSTER_DONE[/** @type {keyof typeof BOOSTER_DONE} */ (action.name)] || "");
  } else if (result.kind === "clear") {
    const last = result.cells[result.cells.length - 1];
    const cell = last[1] * E.COLS + last[0];
    view.popup(cell, `+${result.points}`);
    if (result.match) {
      const [c, r] = result.match.cell;
      view.popup(r * E.COLS + c, "+1 label", "#9ed0ff");
      setStatus("A new image labelled: thank you!", "ok");
      beep(880, 0.12);
    } else {
      if (statusEl.classList.contains("err")) setStatus(""); // the last mistake is no longer news
      beep(660, 0.06);
    }
  } else if (result.kind === "error") {
    view.shake(action.cells.map(/** @param {number[]} cr */ ([c, r]) => r * E.COLS + c));
    setStatus(`Not a match: ${ERROR_TEXT[/** @type {keyof typeof ERROR_TEXT} */ (result.reason)] || result.reason}.`, "err");
    beep(180, 0.18);
  }
  refresh();
  if (G.state.errors > errorsBefore) tick($("hud-errors"));
  sender.urgent = G.state.phase !== E.PLAYING;
  if (ev.includes("level_cleared")) levelClearedOverlay();
  if (ev.includes("level_lost")) gameOverOverlay(`Too many errors on level ${G.state.level}.`);
  const due = result.match || action.type === "next" || sender.pending.length >= BATCH;
  if (due || ev.includes("level_cleared") || ev.includes("level_lost")) sender.flush();
  return result;
}

/** @param {HTMLElement} el */
function tick(el) {
  el.classList.remove("tick");
  void el.offsetWidth; // restart the animation
  el.classList.add("tick");
}

/** @param {[string, string | number][]} figures */
function setFigures(figures) {
  const dl = $("overlay-figures");
  dl.replaceChildren(
    ...figures.map(([label, value]) => {
      const div = document.createElement("div");
      const dt = document.createElement("dt");
      const dd = document.createElement("dd");
      dt.textContent = label;
      dd.textContent = String(value);
      div.append(dt, dd);
      return div;
    }),
  );
}

function levelClearedOverlay() {
  const s = G.state;
  const info = E.levelInfo(s.level);
  const next = E.levelInfo(s.level + 1);
  const unlocked = Object.keys(next.boosters).filter((b) => !(b in info.boosters));
  let text = `Next: level ${next.level}, target ${next.target}, ${next.error_limit} errors allowed.`;
  if (unlocked.length) text += ` New booster: ${unlocked.join(", ")}!`;
  if (info.training && !next.training) text += " From now on new images (?) appear.";
  setFigures([
    ["Score", `${s.score} / ${info.target}`],
    ["Errors", `${s.errors} of ${info.error_limit}`],
    ["Total", s.total],
    ["Images labelled", s.matches],
  ]);
  showOverlay(`Level ${s.level} cleared!`, text, "Next level", () => {
    hideOverlay();
    play({ type: "next" });
    $("board").focus({ preventScroll: true });
  });
}

/** @param {string} text */
function gameOverOverlay(text) {
  const s = G.state;
  setFigures([
    ["Level reached", s.level],
    ["Total", s.total],
    ["Images labelled", s.matches],
  ]);
  showOverlay("Game over", text, "New game", newGame);
}

/**
 * @param {string} title
 * @param {string} text
 * @param {string} button
 * @param {() => void} onClick
 * @param {{cancel?: string, onCancel?: () => void}} [more]
 */
function showOverlay(title, text, button, onClick, more = {}) {
  $("overlay-title").textContent = title;
  $("overlay-text").textContent = text;
  const btn = /** @type {HTMLButtonElement} */ ($("overlay-button"));
  btn.textContent = button;
  btn.onclick = onClick;
  const cancel = /** @type {HTMLButtonElement} */ ($("overlay-cancel"));
  cancel.hidden = !more.cancel;
  cancel.textContent = more.cancel || "";
  cancel.onclick = more.onCancel || null;
  $("overlay").hidden = false;
  btn.focus({ preventScroll: true });
}

function hideOverlay() {
  $("overlay").hidden = true;
  setFigures([]);
}

// --- HUD ---------------------------------------------------------------------------------------

function refresh() {
  const s = G.state;
  if (!s) return;
  const info = E.levelInfo(s.level);
  $("hud-level").textContent = s.level + (info.training ? " (training)" : "");
  $("hud-score").textContent = s.score;
  $("hud-target").textContent = info.target;
  $("hud-progress").style.width = `${Math.min(100, (100 * s.score) / info.target)}%`;
  $("hud-errors").textContent = String(Math.max(0, info.error_limit - s.errors));
  $("hud-total").textContent = s.total;
  for (const btn of /** @type {NodeListOf<HTMLButtonElement>} */ (document.querySelectorAll(".booster"))) {
    const name = /** @type {string} */ (btn.dataset.booster);
    const [unlock, uses, cost] = E.BOOSTERS[name];
    const left = uses - (s.used[name] || 0);
    btn.disabled = !(s.level >= unlock && left > 0 && s.score >= cost && playing());
    /** @type {HTMLElement} */ (btn.querySelector("span")).textContent =
      s.level < unlock ? `from level ${unlock}` : `×${left}${cost ? ` · ${cost} pts` : ""}`;
    btn.classList.toggle("active", G.mode === "remove" && name === "remove");
  }
  root.classList.toggle("inspecting", G.mode === "inspect");
  root.classList.toggle("removing", G.mode === "remove");
  view.draw();
}

function renderAttributes() {
  const list = $("attributes");
  list.replaceChildren();
  G.names.forEach((name, code) => {
    const li = document.createElement("li");
    const tile = G.codes.indexOf(code);
    const c = document.createElement("canvas");
    c.width = c.height = 60;
    if (G.atlas) drawAtlasTile(/** @type {CanvasRenderingContext2D} */ (c.getContext("2d")), G.atlas, G.session.atlas, tile, 0, 0, 60);
    li.append(c, document.createTextNode(name));
    list.append(li);
  });
}

// The board gets the width of its column and the height left for it, so board, HUD and
// controls are in view together: on a phone the HUD sticks to the top (the page scrolls it
// there when a game starts), elsewhere the board starts where the page puts it.
const phone = window.matchMedia("(max-width: 760px)");
function layout() {
  const col = $("board-col");
  const hud = $("hud").getBoundingClientRect().height;
  const controls = $("controls").getBoundingClientRect().height;
  const top = $("board-wrap").getBoundingClientRect().top + window.scrollY;
  const height = phone.matches
    ? window.innerHeight - hud - controls - 20
    : window.innerHeight - top - controls - 16;
  view.layout(col.clientWidth, Math.max(280, height));
  $("controls").style.maxWidth = `${Math.max(view.canvas.clientWidth, 340)}px`; // as wide as the board
}

function bringIntoView() {
  if (phone.matches && window.scrollY === 0) {
    window.scrollTo({ top: $("hud").getBoundingClientRect().top + window.scrollY, behavior: "instant" });
  }
}

// --- modes, the inspector, boosters ------------------------------------------------------------

/** @param {string} mode */
function setMode(mode) {
  G.mode = mode;
  $("inspect-toggle").setAttribute("aria-pressed", String(mode === "inspect"));
  refresh();
}

/** @param {number} i */
function inspect(i) {
  const tile = G.state.board[i];
  const c = /** @type {HTMLCanvasElement} */ ($("inspector-canvas"));
  const size = Math.round(320 * Math.min(3, window.devicePixelRatio || 1)); // the screen's density
  c.width = c.height = size;
  const g = /** @type {CanvasRenderingContext2D} */ (c.getContext("2d"));
  g.imageSmoothingQuality = "high";
  g.fillStyle = "#fff";
  g.fillRect(0, 0, size, size);
  if (G.atlas) drawAtlasTile(g, G.atlas, G.session.atlas, tile, 0, 0, size);
  const code = G.codes[tile];
  // Names only while training (every tile is known then); later the image speaks alone.
  $("inspector-label").textContent =
    code < 0 ? "A new image: which attribute is it?" : E.levelInfo(G.state.level).training ? G.names[code] : "Which attribute is it?";
  inspectorOpened = performance.now();
  $("inspector").hidden = false;
  $("inspector-close").focus({ preventScroll: true }); // Enter or Escape closes it
}

function closeInspector() {
  $("inspector").hidden = true;
  $("board").focus({ preventScroll: true });
}

// A tap that opened the enlarged tile must not close it: on a touch screen the same tap's
// click lands on the backdrop a few milliseconds later. The backdrop closes only for a
// press that started on the backdrop itself.
let inspectorOpened = 0;
let pressedBackdrop = false;
$("inspector").addEventListener("pointerdown", (event) => {
  pressedBackdrop = event.target === $("inspector") && performance.now() - inspectorOpened > 250;
});
$("inspector").addEventListener("click", (event) => {
  if (event.target === $("inspector") && pressedBackdrop) closeInspector();
  pressedBackdrop = false;
});
$("inspector-close").addEventListener("click", closeInspector);

const input = new BoardInput(view, {
  canStart: () => playing() && $("overlay").hidden && $("inspector").hidden,
  onTap: (i) => {
    if (!G.state || !$("overlay").hidden || !$("inspector").hidden) return true;
    if (G.mode === "inspect") {
      inspect(i);
      return true;
    }
    if (G.mode === "remove") {
      setMode("play");
      play({ type: "booster", name: "remove", tile: G.state.board[i] });
      return true;
    }
    return false;
  },
  onChain: (cells) => play({ type: "chain", cells: cells.map((i) => [i % E.COLS, Math.floor(i / E.COLS)]) }),
  onInspect: (i) => {
    if (G.state && $("overlay").hidden) inspect(i);
  },
  onCursor: (i) => announce(i),
  onChainChange: () => {},
});

/** What a screen reader hears for the tile under the keyboard cursor. @param {number} i */
function announce(i) {
  if (!G.state) return;
  const code = G.codes[G.state.board[i]];
  const what = code < 0 ? "a new image" : G.names[code];
  const chain = input.chain;
  const inChain = chain.includes(i) ? `, in the chain (${chain.length} tiles)` : chain.length ? `, chain of ${chain.length}` : "";
  $("board-cursor").textContent = `Row ${Math.floor(i / E.COLS) + 1}, column ${(i % E.COLS) + 1}: ${what}${inChain}`;
}

// Escape closes the enlarged tile or the "end this game?" question, then leaves the inspect
// or remove mode.
document.addEventListener("keydown", (event) => {
  if (event.key !== "Escape") return;
  if (!$("inspector").hidden) closeInspector();
  else if (!$("overlay").hidden && !$("overlay-cancel").hidden) $("overlay-cancel").click();
  else if (G.mode !== "play") {
    setMode("play");
    setStatus("");
  }
});

$("inspect-toggle").addEventListener("click", () => setMode(G.mode === "inspect" ? "play" : "inspect"));

for (const btn of /** @type {NodeListOf<HTMLButtonElement>} */ (document.querySelectorAll(".booster"))) {
  btn.addEventListener("click", () => {
    const name = btn.dataset.booster;
    if (name === "remove") {
      setMode(G.mode === "remove" ? "play" : "remove");
      setStatus(G.mode === "remove" ? "Tap a tile: every tile like it is removed." : "");
      return;
    }
    play({ type: "booster", name });
  });
}

// "New game" ends the running game: ask first.
$("new-game").addEventListener("click", async () => {
  const running = playing() && (G.state.moves > 0 || G.state.level > G.session.start_level);
  if (!running) {
    await sender.flush();
    newGame();
    return;
  }
  showOverlay(
    "End this game?",
    `Your ${G.state.total} points so far stay on your record; this game cannot be continued.`,
    "End it and start a new game",
    async () => {
      await sender.flush();
      newGame();
    },
    {
      cancel: "Keep playing",
      onCancel: () => {
        hideOverlay();
        $("board").focus({ preventScroll: true });
      },
    },
  );
});

// --- sound (off unless the player turns it on; remembered on this device) ---------------------

/** @type {AudioContext | null} */
let audio = null;
/** @param {number} frequency @param {number} seconds */
function beep(frequency, seconds) {
  if (!G.sound) return;
  try {
    audio = audio || new AudioContext();
    const osc = audio.createOscillator();
    const gain = audio.createGain();
    osc.frequency.value = frequency;
    gain.gain.setValueAtTime(0.08, audio.currentTime);
    gain.gain.exponentialRampToValueAtTime(0.0001, audio.currentTime + seconds);
    osc.connect(gain).connect(audio.destination);
    osc.start();
    osc.stop(audio.currentTime + seconds);
  } catch {
    /* no audio here */
  }
}
function showSound() {
  const btn = $("sound-toggle");
  btn.setAttribute("aria-pressed", String(G.sound));
  btn.textContent = `Sound: ${G.sound ? "on" : "off"}`;
}
try {
  G.sound = localStorage.getItem("tilegame-sound") === "on";
} catch {
  G.sound = false;
}
showSound();
$("sound-toggle").addEventListener("click", () => {
  G.sound = !G.sound;
  try {
    localStorage.setItem("tilegame-sound", G.sound ? "on" : "off");
  } catch {
    /* private mode */
  }
  showSound();
});

window.addEventListener("resize", layout);
setInterval(() => sender.flush(), 8000);
document.addEventListener("visibilitychange", () => {
  if (document.visibilityState === "hidden") sender.flush({ keepalive: true });
});

// --- test hook -----------------------------------------------------------------------------

/** @type {any} */ (window).__game = {
  get state() {
    return G.state;
  },
  get sessionId() {
    return G.session && G.session.id;
  },
  get verifiedTotal() {
    return G.session ? Number($("hud-verified").textContent) : 0;
  },
  /** @param {number} [limit] */
  validChains: (limit = 0) => E.validChains(G.state, limit),
  knownChains() {
    return E.validChains(G.state).filter(/** @param {number[][]} ch */ (ch) => ch.every(([c, r]) => G.codes[G.state.board[r * E.COLS + c]] >= 0));
  },
  /** Cells of unknown tiles (new images) on the board. */
  unknownCells() {
    return G.state.board.map((/** @type {number} */ t, /** @type {number} */ i) => (G.codes[t] < 0 ? i : -1)).filter((/** @type {number} */ i) => i >= 0);
  },
  /** @param {number} col @param {number} row */
  cellCentre(col, row) {
    const rect = view.canvas.getBoundingClientRect();
    return { x: rect.left + (col + 0.5) * view.cell, y: rect.top + (row + 0.5) * view.cell };
  },
  get chain() {
    return input.chain.slice();
  },
  idle: () => sender.idle,
  flush: () => sender.flush(),
};

layout();
boot().catch((err) => setStatus(`Could not start the game: ${err}`, "err"));
