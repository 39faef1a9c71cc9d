// @ts-check
// Input on the board: dragging a chain with a pointer (mouse, pen, touch), a long press to
// enlarge a tile, and the keyboard -- arrow keys move a cursor, Space or Enter adds the tile
// under it to the chain (pressed on the chain's last tile it plays the chain), Backspace
// takes the last tile back, Escape cancels, I enlarges the tile under the cursor.
// The page decides what a chain, a tap or a long press does (callbacks).

import { adjacent } from "../canvas.js";

const LONG_PRESS_MS = 550;

/**
 * @typedef {import("./board.js").BoardView} BoardView
 * @typedef {{
 *   canStart: () => boolean,
 *   onTap: (cell: number) => boolean,
 *   onChain: (cells: number[]) => void,
 *   onInspect: (cell: number) => void,
 *   onCursor: (cell: number) => void,
 *   onChainChange: (cells: number[]) => void,
 * }} Handlers
 */

export class BoardInput {
  /**
   * @param {BoardView} view
   * @param {Handlers} handlers
   */
  constructor(view, handlers) {
    this.view = view;
    this.h = handlers;
    /** @type {number[]} */
    this.chain = [];
    this.dragging = false;
    /** @type {ReturnType<typeof setTimeout> | undefined} */
    this.longPress = undefined;
    this.cursor = 0;
    this.cols = view.cols;
    this.rows = view.rows;
    const c = view.canvas;
    c.addEventListener("pointerdown", (e) => this.down(e));
    c.addEventListener("pointermove", (e) => this.move(e));
    c.addEventListener("pointerup", () => this.up());
    c.addEventListener("pointercancel", () => this.cancel());
    c.addEventListener("contextmenu", (e) => e.preventDefault());
    c.addEventListener("keydown", (e) => this.key(e));
    c.addEventListener("focus", () => {
      this.view.set({ showCursor: true, cursor: this.cursor });
      this.h.onCursor(this.cursor);
    });
    c.addEventListener("blur", () => this.view.set({ showCursor: false }));
  }

  /** @param {number[]} chain */
  setChain(chain) {
    this.chain = chain;
    this.view.set({ chain });
    this.h.onChainChange(chain);
  }

  /** @param {PointerEvent} event */
  down(event) {
    const i = this.view.cellAt(event, false);
    if (i < 0) return;
    event.preventDefault();
    if (this.h.onTap(i)) return; // inspect or remove mode took the tap
    if (!this.h.canStart()) return;
    this.view.canvas.setPointerCapture?.(event.pointerId);
    this.dragging = true;
    this.setChain([i]);
    clearTimeout(this.longPress);
    this.longPress = setTimeout(() => {
      if (this.dragging && this.chain.length === 1 && this.chain[0] === i) {
        this.dragging = false;
        this.setChain([]);
        this.h.onInspect(i);
      }
    }, LONG_PRESS_MS);
  }

  /** @param {PointerEvent} event */
  move(event) {
    if (!this.dragging) return;
    const i = this.view.cellAt(event, true);
    if (i < 0 || this.extend(i) === false) return;
    clearTimeout(this.longPress);
  }

  /**
   * Add `i` to the chain if it continues it (or step back along it); false: nothing changed.
   * @param {number} i
   */
  extend(i) {
    const chain = this.chain;
    const last = chain[chain.length - 1];
    if (i === last) return false;
    if (chain.length > 1 && i === chain[chain.length - 2]) {
      this.setChain(chain.slice(0, -1));
      return true;
    }
    if (!chain.includes(i) && adjacent(i, last, this.cols)) {
      this.setChain([...chain, i]);
      return true;
    }
    return false;
  }

  up() {
    if (!this.dragging) return;
    this.dragging = false;
    clearTimeout(this.longPress);
    this.finish();
  }

  finish() {
    const chain = this.chain;
    this.setChain([]);
    if (chain.length >= 3) this.h.onChain(chain);
  }

  cancel() {
    this.dragging = false;
    clearTimeout(this.longPress);
    this.setChain([]);
  }

  /** @param {KeyboardEvent} event */
  key(event) {
    const moves = { ArrowLeft: [-1, 0], ArrowRight: [1, 0], ArrowUp: [0, -1], ArrowDown: [0, 1] };
    const step = moves[/** @type {keyof typeof moves} */ (event.key)];
    if (step) {
      event.preventDefault();
      const c = Math.min(this.cols - 1, Math.max(0, (this.cursor % this.cols) + step[0]));
      const r = Math.min(this.rows - 1, Math.max(0, Math.floor(this.cursor / this.cols) + step[1]));
      this.cursor = r * this.cols + c;
      this.view.set({ cursor: this.cursor, showCursor: true });
      this.h.onCursor(this.cursor);
      return;
    }
    if (event.key === " " || event.key === "Enter") {
      event.preventDefault();
      if (this.h.onTap(this.cursor)) return;
      if (!this.h.canStart()) return;
      const chain = this.chain;
      if (chain.length === 0) this.setChain([this.cursor]);
      else if (chain[chain.length - 1] === this.cursor) this.finish();
      else if (!this.extend(this.cursor)) this.h.onCursor(this.cursor); // not adjacent: say so again
      return;
    }
    if (event.key === "Backspace" && this.chain.length) {
      event.preventDefault();
      this.setChain(this.chain.slice(0, -1));
      return;
    }
    if (event.key === "Escape" && this.chain.length) {
      event.preventDefault();
      event.stopPropagation();
      this.setChain([]);
      return;
    }
    if (event.key === "i" || event.key === "I") {
      event.preventDefault();
      this.h.onInspect(this.cursor);
    }
  }
}
