// @ts-check
// The board on a canvas: tiles from the session's atlas, the chain being drawn, the keyboard
// cursor, a subtle badge on the tiles that are new images, and the feedback a player feels
// (cleared tiles pop and the rest fall, a wrong chain shakes, "+40" / "+1 label" float up).
// `prefers-reduced-motion: reduce` turns the motion off (the board changes at once).

import { drawAtlasTile, roundRect } from "../canvas.js";

const GAP = 3;
const POP_MS = 140;
const FALL_MS = 260;
const FADE_MS = 320;
const SHAKE_MS = 420;
const POPUP_MS = 900;

/**
 * @typedef {{columns: number, tile_size: number}} Atlas
 * @typedef {{board: number[], [key: string]: any}} BoardState
 * @typedef {{state: BoardState | null, codes: number[], atlas: Atlas | null,
 *   image: HTMLImageElement | null, chain: number[], cursor: number, showCursor: boolean}} Model
 */

export class BoardView {
  /**
   * @param {HTMLCanvasElement} canvas
   * @param {{cols: number, rows: number}} size
   */
  constructor(canvas, { cols, rows }) {
    this.canvas = canvas;
    this.ctx = /** @type {CanvasRenderingContext2D} */ (canvas.getContext("2d"));
    this.cols = cols;
    this.rows = rows;
    this.cell = 48;
    /** @type {Model} */
    this.model = { state: null, codes: [], atlas: null, image: null, chain: [], cursor: 0, showCursor: false };
    /** @type {{from: Map<number, number>, popped: {i: number, tile: number}[], t0: number, fade: boolean} | null} */
    this.anim = null;
    /** @type {{cells: number[], t0: number} | null} */
    this.shaking = null;
    /** @type {{x: number, y: number, text: string, colour: string, t0: number}[]} */
    this.popups = [];
    this.reduced = globalThis.matchMedia?.("(prefers-reduced-motion: reduce)").matches ?? false;
    this.frame = 0;
  }

  /**
   * Size the board to fit `width` x `height` CSS pixels (whole cells, the screen's density).
   * @param {number} width
   * @param {number} height
   */
  layout(width, height) {
    const byHeight = height * (this.cols / this.rows);
    const w = Math.max(200, Math.min(width, byHeight, 620));
    this.cell = Math.floor(w / this.cols);
    const dpr = globalThis.devicePixelRatio || 1;
    this.canvas.style.width = `${this.cell * this.cols}px`;
    this.canvas.style.height = `${this.cell * this.rows}px`;
    this.canvas.width = Math.round(this.cell * this.cols * dpr);
    this.canvas.height = Math.round(this.cell * this.rows * dpr);
    this.ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    this.draw();
  }

  /** @param {Partial<Model>} changes */
  set(changes) {
    Object.assign(this.model, changes);
    this.draw();
  }

  /** @param {number} i */
  centre(i) {
    return [((i % this.cols) + 0.5) * this.cell, (Math.floor(i / this.cols) + 0.5) * this.cell];
  }

  /**
   * The cell under a pointer event, -1 outside; `strict`: only near a cell's centre (so a
   * drag along a diagonal does not clip the neighbours).
   * @param {{clientX: number, clientY: number}} event
   * @param {boolean} strict
   */
  cellAt(event, strict) {
    const rect = this.canvas.getBoundingClientRect();
    const x = (event.clientX - rect.left) / this.cell;
    const y = (event.clientY - rect.top) / this.cell;
    const c = Math.floor(x);
    const r = Math.floor(y);
    if (c < 0 || c >= this.cols || r < 0 || r >= this.rows) return -1;
    if (strict && Math.hypot(x - c - 0.5, y - r - 0.5) > 0.42) return -1;
    return r * this.cols + c;
  }

  /**
   * Animate the board after an action: `before` is the board it replaced.
   * @param {{kind: string, cells: number[][], events: string[]}} result
   * @param {number[]} before
   */
  animate(result, before) {
    if (result.kind === "error") return;
    if (this.reduced) {
      this.draw();
      return;
    }
    const cleared = new Set(result.cells.map(([c, r]) => r * this.cols + c));
    const settled = !result.events.some((e) => ["reshuffled", "regenerated", "repaired"].includes(e));
    const from = new Map();
    if (cleared.size && settled) {
      for (let c = 0; c < this.cols; c++) {
        const kept = [];
        for (let r = 0; r < this.rows; r++) if (!cleared.has(r * this.cols + c)) kept.push(r);
        const gapRows = this.rows - kept.length;
        kept.forEach((oldRow, j) => from.set((gapRows + j) * this.cols + c, oldRow - (gapRows + j)));
        for (let r = 0; r < gapRows; r++) from.set(r * this.cols + c, -gapRows);
      }
    }
    const popped = settled ? [...cleared].map((i) => ({ i, tile: before[i] })) : [];
    this.anim = { from, popped, t0: performance.now(), fade: from.size === 0 };
    this.kick();
  }

  /** A wrong chain shakes. @param {number[]} cells */
  shake(cells) {
    this.shaking = { cells, t0: performance.now() };
    this.kick();
  }

  /**
   * Text floating up from a cell ("+40", "+1 label").
   * @param {number} i
   * @param {string} text
   * @param {string} [colour]
   */
  popup(i, text, colour = "#ffffff") {
    const [x, y] = this.centre(i);
    this.popups.push({ x, y, text, colour, t0: performance.now() });
    this.kick();
  }

  kick() {
    if (!this.frame) this.frame = requestAnimationFrame(() => this.draw());
  }

  /**
   * @param {number} tile
   * @param {number} x
   * @param {number} y
   * @param {number} size
   * @param {CanvasRenderingContext2D} [g]
   */
  tileImage(tile, x, y, size, g = this.ctx) {
    const { image, atlas } = this.model;
    if (image && atlas) drawAtlasTile(g, image, atlas, tile, x, y, size);
  }

  draw() {
    this.frame = 0;
    const { state, codes, chain, cursor, showCursor } = this.model;
    if (!state) return;
    const g = this.ctx;
    const cs = this.cell;
    const now = performance.now();
    g.clearRect(0, 0, cs * this.cols, cs * this.rows);
    let pop = 1;
    let fall = 1;
    const anim = this.anim;
    if (anim) {
      const t = now - anim.t0;
      if (anim.fade) {
        fall = Math.min(1, t / FADE_MS);
        pop = 1;
      } else {
        pop = Math.min(1, t / POP_MS);
        fall = Math.min(1, Math.max(0, t - POP_MS) / FALL_MS);
      }
      if (fall >= 1) this.anim = null;
    }
    const ease = 1 - (1 - fall) ** 3;
    let shakeX = 0;
    const shaking = this.shaking;
    let shaken = new Set();
    if (shaking) {
      const t = (now - shaking.t0) / SHAKE_MS;
      if (t >= 1) this.shaking = null;
      else {
        shakeX = Math.sin(t * Math.PI * 6) * cs * 0.09 * (1 - t);
        shaken = new Set(shaking.cells);
      }
    }
    const inChain = new Set(chain);
    for (let i = 0; i < state.board.length; i++) {
      const tile = state.board[i];
      let x = (i % this.cols) * cs;
      let y = Math.floor(i / this.cols) * cs;
      let alpha = 1;
      if (anim) {
        if (anim.fade) alpha = ease;
        else if (pop < 1 && anim.popped.length) alpha = 0; // the new board appears after the pop
        else {
          const from = anim.from.get(i);
          if (from !== undefined) y += from * cs * (1 - ease);
        }
      }
      if (shaken.has(i)) x += shakeX;
      g.save();
      g.globalAlpha = alpha;
      roundRect(g, x + GAP / 2, y + GAP / 2, cs - GAP, cs - GAP, cs * 0.14);
      g.fillStyle = "#fff";
      g.fill();
      g.clip();
      this.tileImage(tile, x + GAP / 2, y + GAP / 2, cs - GAP);
      if (inChain.has(i)) {
        g.fillStyle = "rgba(224, 122, 47, .28)";
        g.fill();
      }
      if (shaken.has(i)) {
        g.fillStyle = "rgba(224, 72, 72, .35)";
        g.fill();
      }
      g.restore();
      if (alpha > 0 && codes[tile] < 0) this.badge(x, y, alpha);
      if (inChain.has(i)) {
        g.lineWidth = 3;
        g.strokeStyle = "#e07a2f";
        roundRect(g, x + GAP / 2 + 1, y + GAP / 2 + 1, cs - GAP - 2, cs - GAP - 2, cs * 0.14);
        g.stroke();
      }
    }
    if (anim && pop < 1) {
      for (const { i, tile } of anim.popped) {
        const [cx, cy] = this.centre(i);
        const s = (cs - GAP) * (1 - 0.6 * pop);
        g.save();
        g.globalAlpha = 1 - pop;
        this.tileImage(tile, cx - s / 2, cy - s / 2, s);
        g.restore();
      }
    }
    if (showCursor && cursor >= 0) {
      const x = (cursor % this.cols) * cs;
      const y = Math.floor(cursor / this.cols) * cs;
      g.lineWidth = 3;
      g.setLineDash([5, 3]);
      g.strokeStyle = "#1b5fd1";
      roundRect(g, x + 1.5, y + 1.5, cs - 3, cs - 3, cs * 0.16);
      g.stroke();
      g.setLineDash([]);
    }
    if (chain.length > 1) {
      g.lineWidth = Math.max(4, cs * 0.12);
      g.lineCap = g.lineJoin = "round";
      g.strokeStyle = "rgba(224, 122, 47, .85)";
      g.beginPath();
      chain.forEach((i, k) => {
        const [x, y] = this.centre(i);
        if (k === 0) g.moveTo(x, y);
        else g.lineTo(x, y);
      });
      g.stroke();
      const [x, y] = this.centre(chain[0]);
      g.fillStyle = "#e07a2f";
      g.beginPath();
      g.arc(x, y, cs * 0.1, 0, 2 * Math.PI);
      g.fill();
    }
    this.popups = this.popups.filter((p) => now - p.t0 < POPUP_MS);
    for (const p of this.popups) {
      const t = this.reduced ? 0 : (now - p.t0) / POPUP_MS;
      g.font = `700 ${Math.round(cs * 0.42)}px system-ui, sans-serif`;
      g.textAlign = "center";
      g.globalAlpha = 1 - t;
      g.fillStyle = p.colour;
      g.strokeStyle = "rgba(30, 40, 70, 1)";
      g.lineWidth = 4;
      g.strokeText(p.text, p.x, p.y - t * cs);
      g.fillText(p.text, p.x, p.y - t * cs);
      g.globalAlpha = 1;
    }
    if (this.anim || this.shaking || this.popups.length) this.kick();
  }

  // A new image (an unknown tile): a small sparkle in the corner. Two of them in one chain
  // cannot clear (the rules allow one), so a player should be able to see which they are.
  /**
   * @param {number} x
   * @param {number} y
   * @param {number} alpha
   */
  badge(x, y, alpha) {
    const g = this.ctx;
    const cs = this.cell;
    const r = Math.max(4, cs * 0.13);
    const cx = x + cs - GAP / 2 - r - 1;
    const cy = y + GAP / 2 + r + 1;
    g.save();
    g.globalAlpha = alpha;
    g.fillStyle = "#1b5fd1";
    g.strokeStyle = "#fff";
    g.lineWidth = 1.5;
    g.beginPath();
    g.arc(cx, cy, r, 0, 2 * Math.PI);
    g.fill();
    g.stroke();
    g.fillStyle = "#fff";
    g.font = `700 ${Math.round(r * 1.5)}px system-ui, sans-serif`;
    g.textAlign = "center";
    g.textBaseline = "middle";
    g.fillText("?", cx, cy + 0.5);
    g.restore();
  }
}
