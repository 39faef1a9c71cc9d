// The tile-matching game's rules: the same rules as tilegame/engine.py, whose module
// docstring pins every choice; this file mirrors it line for line (integer arithmetic only)
// and tests/vectors/*.json prove the two equal. An ES module: no DOM, no imports, no build.
//
// Pinned (see engine.py for the full text):
// - Generator Mulberry32 (>>> 0 after every add and multiply); below(n) = floor(u * n / 2^32).
// - Tile set: integer codes, >= 0 known attribute id, -1 unknown; cells hold tile indices.
//   Training levels (1-2) draw known[below(#known)]; other levels draw below(#tiles), an
//   unknown drawn while the board holds UNKNOWN_CAP (4) unknown cells is replaced by one more
//   draw known[below(#known)].
// - Board 8 x 10, board[row * 8 + col], row 0 on top, cells named [col, row]; new boards
//   filled row-major; after a clear tiles fall keeping order, refill column by column, each
//   top to bottom.
// - A legal chain (3..80 distinct cells, each 8-adjacent to the previous) clears iff it has
//   >= 1 known tile, <= 1 unknown cell and one attribute; one unknown -> a match. Otherwise a
//   player error: "no_known", "too_many_unknown", "mixed_attributes" (first that applies).
// - Illegal actions throw ReplayError(code) and leave the state untouched; codes in order:
//   bad_action / booster_unknown, game_over / level_cleared / not_cleared, too_short,
//   too_long, per cell bad_action / out_of_bounds / repeated_cell / not_adjacent, then
//   booster_locked, booster_used_up, booster_unaffordable, bad_tile.
// - Points 10 * L + 5 * (L - 3)^2, + 15 for a match. Level table below; cleared when
//   score >= target, lost (game over) when errors > error limit; {"type": "next"} starts
//   the next level after a clear.
// - Boosters: shuffle (level 3, 2 uses, cost 0), reload (level 4, 1 use, cost 0), remove
//   (level 5, 1 use, cost 20, "tile": i must be on the board).
// - No clearing chain after a board change: <= 8 automatic shuffles, <= 2 regenerations,
//   then cells (0,9) (1,9) (2,9) get the lowest known tile index.
// - Digest: SHA-256 hex (implemented below) of the canonical state JSON (sorted keys, no
//   spaces, integers only), byte-identical to engine.py's.
//
// API (Python name in brackets): newGame(seed, tiles, level = 1) [new_game],
// apply(state, action) [apply], replay(seed, tiles, actions, level = 1, fromState = null)
// -> [state, results] [replay], hasValidChain [has_valid_chain], validChains(state, limit)
// [valid_chains], digest, stateToJson / stateFromJson [state_to_json / state_from_json],
// canonicalJson, copyState, levelInfo, chainPoints, encodeTiles, mulberry32,
// generatorOutputs, sha256Hex, ReplayError (.code, .detail, .index).

export const COLS = 8;
export const ROWS = 10;
export const CELLS = COLS * ROWS;
export const UNKNOWN = -1;
const EMPTY = -1;
export const UNKNOWN_CAP = 4;
export const MATCH_BONUS = 15;
export const MAX_AUTO_SHUFFLES = 8, MAX_REGENERATIONS = 2;
export const MAX_TILES = 256, MAX_ATTRIBUTE = 65535, MAX_LEVEL = 9999;
export const TRAINING_LEVELS = 2;
export const PLAYING = 0, CLEARED = 1, OVER = 2; // state.phase
export const STATE_VERSION = 1;
const MASK32 = 4294967295; // 2**32 - 1

export const LEVEL_TABLE = Object.freeze([
  [200, 6], [300, 5], [400, 5], [500, 4], [600, 4],
  [750, 3], [900, 3], [1050, 2], [1200, 2], [1400, 1],
]);
// name -> [unlocked at level, uses per level, cost in points]
export const BOOSTERS = Object.freeze({ shuffle: [3, 2, 0], reload: [4, 1, 0], remove: [5, 1, 20] });
export const BOOSTER_NAMES = Object.freeze(["reload", "remove", "shuffle"]);

const NEIGHBOURS = [];
for (let i = 0; i < CELLS; i++) {
  const c = i % COLS, r = Math.floor(i / COLS);
  const out = [];
  for (let dr = -1; dr <= 1; dr++) {
    for (let dc = -1; dc <= 1; dc++) {
      if ((dc || dr) && c + dc >= 0 && c + dc < COLS && r + dr >= 0 && r + dr < ROWS) {
        out.push((r + dr) * COLS + c + dc);
      }
    }
  }
  NEIGHBOURS.push(out);
}

export class ReplayError extends Error {
  constructor(code, detail = "", index = null) {
    super(detail ? `${code}: ${detail}` : code);
    this.name = "ReplayError";
    this.code = code;
    this.detail = detail;
    this.index = index;
  }
}

export function mulberry32(state) {
  state = (state + 0x6d2b79f5) >>> 0;
  let t = state;
  t = Math.imul(t ^ (t >>> 15), t | 1) >>> 0;
  t = (t ^ ((t + (Math.imul(t ^ (t >>> 7), t | 61) >>> 0)) >>> 0)) >>> 0;
  return [state, (t ^ (t >>> 14)) >>> 0];
}

export function generatorOutputs(seed, count) {
  const out = [];
  let s = seed >>> 0;
  for (let k = 0, u; k < count; k++) {
    [s, u] = mulberry32(s);
    out.push(u);
  }
  return out;
}

function below(state, n) {
  const [next, u] = mulberry32(state.rng);
  state.rng = next;
  return Math.floor((u * n) / 4294967296);
}

function levelRow(level) {
  if (level <= LEVEL_TABLE.length) return LEVEL_TABLE[level - 1];
  const last = LEVEL_TABLE[LEVEL_TABLE.length - 1];
  return [last[0] + 200 * (level - LEVEL_TABLE.length), last[1]];
}

export function levelInfo(level) {
  const [target, limit] = levelRow(level);
  const boosters = {};
  for (const n of BOOSTER_NAMES) if (level >= BOOSTERS[n][0]) boosters[n] = BOOSTERS[n][1];
  return { level, target, error_limit: limit, training: level <= TRAINING_LEVELS, boosters };
}

export function chainPoints(length, matched) {
  return 10 * length + 5 * (length - 3) * (length - 3) + (matched ? MATCH_BONUS : 0);
}

function asInt(v) {
  return typeof v === "number" && Number.isInteger(v) ? v : null;
}

function isObject(v) {
  return typeof v === "object" && v !== null && !Array.isArray(v);
}

function checkTiles(tiles) {
  if (!Array.isArray(tiles) || tiles.length < 1 || tiles.length > MAX_TILES) {
    throw new ReplayError("bad_tileset", `a list of 1..${MAX_TILES} codes`);
  }
  const out = [];
  for (const code of tiles) {
    const v = asInt(code);
    if (v === null || v < UNKNOWN || v > MAX_ATTRIBUTE) {
      throw new ReplayError("bad_tileset", `bad code ${JSON.stringify(code)}`);
    }
    out.push(v);
  }
  if (out.every((v) => v === UNKNOWN)) throw new ReplayError("bad_tileset", "no known tile");
  return out;
}

// [{attribute: name} | {token: t}] -> [codes, attribute names by id]
export function encodeTiles(tiles) {
  const names = [];
  const codes = [];
  for (const tile of tiles) {
    if ("attribute" in tile) {
      const name = String(tile.attribute);
      if (!names.includes(name)) names.push(name);
      codes.push(names.indexOf(name));
    } else {
      codes.push(UNKNOWN);
    }
  }
  return [codes, names];
}

function knownTiles(tiles) {
  return tiles.flatMap((code, i) => (code !== UNKNOWN ? [i] : []));
}

function drawTile(state, known, unknownOnBoard) {
  if (state.level <= TRAINING_LEVELS) return known[below(state, known.length)];
  let t = below(state, state.tiles.length);
  if (state.tiles[t] === UNKNOWN && unknownOnBoard >= UNKNOWN_CAP) {
    t = known[below(state, known.length)];
  }
  return t;
}

function fill(state) {
  const known = knownTiles(state.tiles);
  let unknown = 0;
  for (let i = 0; i < CELLS; i++) {
    const t = drawTile(state, known, unknown);
    state.board[i] = t;
    if (state.tiles[t] === UNKNOWN) unknown++;
  }
}

function gravityRefill(state) {
  const { board, tiles } = state;
  for (let c = 0; c < COLS; c++) {
    const kept = [];
    for (let r = 0; r < ROWS; r++) if (board[r * COLS + c] !== EMPTY) kept.push(board[r * COLS + c]);
    const gap = ROWS - kept.length;
    for (let r = 0; r < ROWS; r++) board[r * COLS + c] = r < gap ? EMPTY : kept[r - gap];
  }
  let unknown = 0;
  for (const t of board) if (t !== EMPTY && tiles[t] === UNKNOWN) unknown++;
  const known = knownTiles(tiles);
  for (let c = 0; c < COLS; c++) {
    for (let r = 0; r < ROWS; r++) {
      const i = r * COLS + c;
      if (board[i] !== EMPTY) break;
      const t = drawTile(state, known, unknown);
      board[i] = t;
      if (tiles[t] === UNKNOWN) unknown++;
    }
  }
}

function shuffle(state) {
  const board = state.board;
  for (let i = CELLS - 1; i > 0; i--) {
    const j = below(state, i + 1);
    [board[i], board[j]] = [board[j], board[i]];
  }
}

function codesOf(state) {
  return state.board.map((t) => state.tiles[t]);
}

export function hasValidChain(state) {
  const codes = codesOf(state);
  for (let m = 0; m < CELLS; m++) {
    const cm = codes[m];
    if (cm !== UNKNOWN) {
      let same = 0, unknown = 0;
      for (const n of NEIGHBOURS[m]) {
        if (codes[n] === cm) same++;
        else if (codes[n] === UNKNOWN) unknown++;
      }
      if (same >= 2 || (same && unknown)) return true;
    } else {
      const seen = new Set();
      for (const n of NEIGHBOURS[m]) {
        const c = codes[n];
        if (c !== UNKNOWN) {
          if (seen.has(c)) return true;
          seen.add(c);
        }
      }
    }
  }
  return false;
}

function tripleClears(a, m, b) {
  const known = new Set([a, m, b].filter((c) => c !== UNKNOWN));
  const unknown = [a, m, b].filter((c) => c === UNKNOWN).length;
  return known.size === 1 && unknown <= 1;
}

const cellOf = (i) => [i % COLS, Math.floor(i / COLS)];

export function validChains(state, limit = 0) {
  const codes = codesOf(state);
  const out = [];
  for (let m = 0; m < CELLS; m++) {
    const nb = NEIGHBOURS[m];
    for (let x = 0; x < nb.length; x++) {
      for (let y = x + 1; y < nb.length; y++) {
        const a = nb[x], b = nb[y];
        if (tripleClears(codes[a], codes[m], codes[b])) {
          out.push([a, m, b].map(cellOf));
          if (limit && out.length >= limit) return out;
        }
      }
    }
  }
  return out;
}

function ensurePlayable(state, events) {
  if (hasValidChain(state)) return;
  for (let k = 0; k < MAX_AUTO_SHUFFLES; k++) {
    shuffle(state);
    state.reshuffles++;
    events.push("reshuffled");
    if (hasValidChain(state)) return;
  }
  for (let k = 0; k < MAX_REGENERATIONS; k++) {
    fill(state);
    events.push("regenerated");
    if (hasValidChain(state)) return;
  }
  const t = knownTiles(state.tiles)[0];
  for (let c = 0; c < 3; c++) state.board[(ROWS - 1) * COLS + c] = t;
  events.push("repaired");
}

function startLevel(state, level) {
  state.level = level;
  state.phase = PLAYING;
  state.score = 0;
  state.errors = 0;
  state.used = { reload: 0, remove: 0, shuffle: 0 };
}

export function newGame(seed, tiles, level = 1) {
  const s = asInt(seed);
  if (s === null || s < 0 || s > MASK32) throw new ReplayError("bad_seed", "an integer 0 <= seed < 2**32");
  const lv = asInt(level);
  if (lv === null || lv < 1 || lv > MAX_LEVEL) throw new ReplayError("bad_level", `an integer 1..${MAX_LEVEL}`);
  const state = {
    board: new Array(CELLS).fill(EMPTY), errors: 0, level: lv, matches: 0, moves: 0,
    phase: PLAYING, reshuffles: 0, rng: s, score: 0, seed: s, tiles: checkTiles(tiles),
    total: 0, used: {}, v: STATE_VERSION,
  };
  startLevel(state, lv);
  fill(state);
  ensurePlayable(state, []);
  return state;
}

export function copyState(state) {
  return { ...state, board: [...state.board], tiles: [...state.tiles], used: { ...state.used } };
}

function result(kind, extra = {}) {
  return {
    ok: kind !== "error", kind, reason: null, cells: [], points: 0, match: null, events: [], ...extra,
  };
}

function checkKeys(action, keys) {
  const have = Object.keys(action);
  if (have.length !== keys.length || !keys.every((k) => have.includes(k))) {
    throw new ReplayError("bad_action", `keys must be ${JSON.stringify([...keys].sort())}`);
  }
}

function checkPhase(state, kind) {
  if (state.phase === OVER) throw new ReplayError("game_over", "the game has ended");
  if (kind === "next") {
    if (state.phase !== CLEARED) throw new ReplayError("not_cleared", "the level is still being played");
  } else if (state.phase === CLEARED) {
    throw new ReplayError("level_cleared", "the level is cleared: start the next one");
  }
}

function chainCells(cells) {
  if (cells.length < 3) throw new ReplayError("too_short", "a chain has at least 3 cells");
  if (cells.length > CELLS) throw new ReplayError("too_long", `a chain has at most ${CELLS} cells`);
  const out = [];
  const seen = new Set();
  cells.forEach((cell, k) => {
    if (!Array.isArray(cell) || cell.length !== 2) throw new ReplayError("bad_action", `cell ${k} is not [col, row]`);
    const c = asInt(cell[0]), r = asInt(cell[1]);
    if (c === null || r === null) throw new ReplayError("bad_action", `cell ${k} is not [col, row]`);
    if (!(c >= 0 && c < COLS && r >= 0 && r < ROWS)) {
      throw new ReplayError("out_of_bounds", `cell ${k} is outside the board`);
    }
    const i = r * COLS + c;
    if (seen.has(i)) throw new ReplayError("repeated_cell", `cell ${k} repeats`);
    if (out.length) {
      const p = out[out.length - 1];
      if (Math.max(Math.abs((p % COLS) - c), Math.abs(Math.floor(p / COLS) - r)) !== 1) {
        throw new ReplayError("not_adjacent", `cell ${k} is not next to cell ${k - 1}`);
      }
    }
    seen.add(i);
    out.push(i);
  });
  return out;
}

function applyChain(state, cells) {
  const { tiles, board } = state;
  const codes = cells.map((i) => tiles[board[i]]);
  const unknown = codes.flatMap((code, k) => (code === UNKNOWN ? [k] : []));
  const attrs = new Set(codes.filter((code) => code !== UNKNOWN));
  let reason = null;
  if (attrs.size === 0) reason = "no_known";
  else if (unknown.length > 1) reason = "too_many_unknown";
  else if (attrs.size > 1) reason = "mixed_attributes";
  state.moves++;
  if (reason !== null) {
    state.errors++;
    const events = [];
    if (state.errors > levelRow(state.level)[1]) {
      state.phase = OVER;
      events.push("level_lost");
    }
    return result("error", { reason, events });
  }
  let match = null;
  if (unknown.length) {
    const i = cells[unknown[0]];
    match = { tile: board[i], attribute: [...attrs][0], cell: cellOf(i) };
    state.matches++;
  }
  const points = chainPoints(cells.length, match !== null);
  state.score += points;
  state.total += points;
  for (const i of cells) board[i] = EMPTY;
  gravityRefill(state);
  const events = [];
  if (state.score >= levelRow(state.level)[0]) {
    state.phase = CLEARED;
    events.push("level_cleared");
  } else {
    ensurePlayable(state, events);
  }
  return result("clear", { cells: cells.map(cellOf), points, match, events });
}

function applyBooster(state, action) {
  const name = action.name;
  const [unlock, uses, cost] = BOOSTERS[name];
  let tile = -1;
  if (name === "remove") {
    const t = asInt(action.tile);
    if (t === null) throw new ReplayError("bad_action", "remove needs an integer tile");
    tile = t;
  }
  checkPhase(state, "booster");
  if (state.level < unlock) throw new ReplayError("booster_locked", `${name} unlocks at level ${unlock}`);
  if (state.used[name] >= uses) throw new ReplayError("booster_used_up", `${name} has no uses left on this level`);
  if (state.score < cost) throw new ReplayError("booster_unaffordable", `${name} costs ${cost} points`);
  if (name === "remove" && !state.board.includes(tile)) throw new ReplayError("bad_tile", "that tile is not on the board");
  state.used[name]++;
  state.score -= cost;
  state.total -= cost;
  state.moves++;
  const cleared = [];
  if (name === "shuffle") {
    shuffle(state);
  } else if (name === "reload") {
    fill(state);
  } else {
    for (let i = 0; i < CELLS; i++) {
      if (state.board[i] === tile) {
        state.board[i] = EMPTY;
        cleared.push(cellOf(i));
      }
    }
    gravityRefill(state);
  }
  const events = [];
  ensurePlayable(state, events);
  return result("booster", { cells: cleared, points: 0 - cost, events }); // 0 - cost: never -0
}

// Apply one action in place; throw ReplayError (state untouched) if it is illegal.
export function apply(state, action) {
  if (!isObject(action) || !["chain", "booster", "next"].includes(action.type)) {
    throw new ReplayError("bad_action", "type must be chain, booster or next");
  }
  const kind = action.type;
  if (kind === "chain") {
    checkKeys(action, ["type", "cells"]);
    if (!Array.isArray(action.cells)) throw new ReplayError("bad_action", "cells must be a list");
    checkPhase(state, kind);
    return applyChain(state, chainCells(action.cells));
  }
  if (kind === "booster") {
    const name = action.name;
    if (typeof name !== "string") throw new ReplayError("bad_action", "booster needs a name");
    if (!Object.hasOwn(BOOSTERS, name)) throw new ReplayError("booster_unknown", `no booster ${JSON.stringify(name)}`);
    checkKeys(action, name === "remove" ? ["type", "name", "tile"] : ["type", "name"]);
    return applyBooster(state, action);
  }
  checkKeys(action, ["type"]);
  checkPhase(state, kind);
  state.moves++;
  startLevel(state, state.level + 1);
  fill(state);
  const events = ["level_started"];
  ensurePlayable(state, events);
  return result("next", { events });
}

// Replay from a new game (or a copy of fromState, which must belong to seed and tiles).
// Returns [state, results]; throws ReplayError with .index set to the failing action.
export function replay(seed, tiles, actions, level = 1, fromState = null) {
  let state;
  if (fromState === null) {
    state = newGame(seed, tiles, level);
  } else {
    const codes = checkTiles(tiles);
    if (fromState.seed !== seed || canonicalJson(fromState.tiles) !== canonicalJson(codes)) {
      throw new ReplayError("state_mismatch", "the state belongs to another seed or tile set");
    }
    state = copyState(fromState);
  }
  if (!Array.isArray(actions)) throw new ReplayError("bad_action", "actions must be a list");
  const results = [];
  actions.forEach((action, k) => {
    try {
      results.push(apply(state, action));
    } catch (exc) {
      if (exc instanceof ReplayError) exc.index = k;
      throw exc;
    }
  });
  return [state, results];
}

// Sorted keys, no spaces: byte-identical to Python's json.dumps(sort_keys=True, separators).
export function canonicalJson(value) {
  if (value === null) return "null";
  if (typeof value === "boolean") return value ? "true" : "false";
  if (typeof value === "number") {
    if (!Number.isSafeInteger(value)) throw new ReplayError("bad_state", "integers only");
    return String(value);
  }
  if (typeof value === "string") return JSON.stringify(value).replace(/[\u007f-\uffff]/g, (ch) => `\\u${ch.charCodeAt(0).toString(16).padStart(4, "0")}`);
  if (Array.isArray(value)) return `[${value.map(canonicalJson).join(",")}]`;
  const keys = Object.keys(value).sort();
  return `{${keys.map((k) => `${canonicalJson(k)}:${canonicalJson(value[k])}`).join(",")}}`;
}

export function stateToJson(state) {
  return canonicalJson(state);
}

const STATE_KEYS = ["board", "errors", "level", "matches", "moves", "phase", "reshuffles",
  "rng", "score", "seed", "tiles", "total", "used", "v"];

export function stateFromJson(text) {
  let d;
  try {
    d = JSON.parse(text);
  } catch {
    throw new ReplayError("bad_state", "not JSON");
  }
  const bad = (detail) => new ReplayError("bad_state", detail);
  if (!isObject(d) || Object.keys(d).length !== STATE_KEYS.length || !STATE_KEYS.every((k) => Object.hasOwn(d, k)) || d.v !== STATE_VERSION) {
    throw bad("wrong keys or version");
  }
  for (const key of STATE_KEYS) {
    if (key === "board" || key === "tiles" || key === "used") continue;
    const v = asInt(d[key]);
    if (v === null || v < 0) throw bad(`${key} must be a non-negative integer`);
  }
  const tiles = checkTiles(d.tiles);
  if (!Array.isArray(d.board) || d.board.length !== CELLS || d.board.some((t) => asInt(t) === null || t < 0 || t >= tiles.length)) {
    throw bad("board must hold 80 tile indices");
  }
  const used = d.used;
  if (!isObject(used) || Object.keys(used).length !== 3 || !BOOSTER_NAMES.every((n) => Object.hasOwn(used, n))) {
    throw bad("used must name every booster");
  }
  if (BOOSTER_NAMES.some((n) => asInt(used[n]) === null || used[n] < 0) || d.seed > MASK32 || d.rng > MASK32 || d.level < 1 || d.level > MAX_LEVEL || d.phase > OVER) {
    throw bad("a value is out of range");
  }
  return { ...d, tiles, board: [...d.board], used: { reload: used.reload, remove: used.remove, shuffle: used.shuffle } };
}

// SHA-256 (FIPS 180-4) of the UTF-8 bytes of text, as lowercase hex.
const K256 = new Uint32Array([
  0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
  0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
  0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
  0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
  0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
  0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
  0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
  0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2,
]);
const rotr = (x, n) => (x >>> n) | (x << (32 - n));

export function sha256Hex(text) {
  const bytes = new TextEncoder().encode(text);
  const total = Math.ceil((bytes.length + 9) / 64) * 64;
  const buf = new Uint8Array(total);
  buf.set(bytes);
  buf[bytes.length] = 0x80;
  const view = new DataView(buf.buffer);
  const bits = bytes.length * 8;
  view.setUint32(total - 8, Math.floor(bits / 4294967296));
  view.setUint32(total - 4, bits >>> 0);
  const h = [0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19];
  const w = new Uint32Array(64);
  for (let off = 0; off < total; off += 64) {
    for (let i = 0; i < 16; i++) w[i] = view.getUint32(off + 4 * i);
    for (let i = 16; i < 64; i++) {
      const s0 = rotr(w[i - 15], 7) ^ rotr(w[i - 15], 18) ^ (w[i - 15] >>> 3);
      const s1 = rotr(w[i - 2], 17) ^ rotr(w[i - 2], 19) ^ (w[i - 2] >>> 10);
      w[i] = (w[i - 16] + s0 + w[i - 7] + s1) >>> 0;
    }
    let [a, b, c, d, e, f, g, hh] = h;
    for (let i = 0; i < 64; i++) {
      const t1 = (hh + (rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25)) + ((e & f) ^ (~e & g)) + K256[i] + w[i]) >>> 0;
      const t2 = ((rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22)) + ((a & b) ^ (a & c) ^ (b & c))) >>> 0;
      [hh, g, f, e, d, c, b, a] = [g, f, e, (d + t1) >>> 0, c, b, a, (t1 + t2) >>> 0];
    }
    const out = [a, b, c, d, e, f, g, hh];
    for (let i = 0; i < 8; i++) h[i] = (h[i] + out[i]) >>> 0;
  }
  return h.map((x) => x.toString(16).padStart(8, "0")).join("");
}

export function digest(state) {
  return sha256Hex(stateToJson(state));
}
