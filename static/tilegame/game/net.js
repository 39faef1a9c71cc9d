// @ts-check
// Proof of Play on the wire: the game page's moves go to the server in batches.
//
//   * a batch is {seed, start, actions, digest}: the actions the server has not verified
//     yet, from `start` (the number it has verified), and the page's digest after them;
//   * one batch is in flight at a time; actions played meanwhile wait for the next one;
//   * a batch holds no more than the session's move budget allows: the sender keeps its own
//     copy of the server's token bucket (`move_budget`: at most `burst` actions, refilled at
//     `per_second`, `available` now), waits for it to refill, and sends a longer queue in
//     several batches (the digest of a partial batch comes from the page: `stateAfter`);
//     a 429 too_fast keeps the moves and sends them again later;
//   * a 2xx verifies the batch; a 4xx means the server does not share this history, so the
//     page takes the server's verified session back (resync); a 5xx or a network error
//     keeps the actions and they are sent again with the next flush.
//
// Nothing here touches the DOM: the page passes `fetch` and callbacks, so the batching is
// tested under node with a fake fetch (tests/js/game_net.test.mjs).

const PACE = 0.9; // refill the copy a little slower than the server does

/**
 * @typedef {{type: string, [key: string]: unknown}} Action
 * @typedef {{digest: string, state: unknown}} After
 * @typedef {{ok: boolean, status: number, data: any}} Reply
 * @typedef {{
 *   onVerified?: (data: any) => void,
 *   onResync?: (session: any, reason: string) => void,
 *   onGone?: () => void,
 *   onStatus?: (text: string, kind: string) => void,
 * }} Callbacks
 */

export class MoveSender {
  /**
   * @param {{fetch: typeof fetch, api: string, csrf: string,
   *   now?: () => number, setTimer?: (f: () => void, ms: number) => unknown} & Callbacks} options
   */
  constructor({ fetch, api, csrf, now, setTimer, ...callbacks }) {
    this.fetch = fetch;
    this.apiBase = api;
    this.csrf = csrf;
    this.on = callbacks;
    /** @type {any} */
    this.session = null;
    this.verified = 0;
    /** @type {Action[]} */
    this.pending = [];
    this.sending = false;
    /** The page's state after the first `n` pending actions. @type {(n: number) => After} */
    this.stateAfter = () => ({ digest: "", state: null });
    /** The state the server has verified (opaque here; the page replays from it). */
    this.base = /** @type {unknown} */ (null);
    this.now = now || (() => performance.now() / 1000);
    this.setTimer = setTimer || ((f, ms) => setTimeout(f, ms));
    this.tokens = 0;
    this.tokensAt = 0;
    /** @type {unknown} */
    this.retry = null;
    /** Set by the page while the game is not in play (a level end): waiting moves go now. */
    this.urgent = false;
  }

  /**
   * A JSON call to the game API. A body makes it a POST with the CSRF header.
   * @param {string} path
   * @param {unknown} [body]
   * @param {{keepalive?: boolean}} [options]
   * @returns {Promise<Reply>}
   */
  async api(path, body, options = {}) {
    /** @type {RequestInit & {headers: Record<string, string>}} */
    const init = {
      method: body === undefined ? "GET" : "POST",
      credentials: "same-origin",
      headers: { Accept: "application/json" },
      keepalive: Boolean(options.keepalive),
    };
    if (body !== undefined) {
      init.headers["Content-Type"] = "application/json";
      init.headers["X-CSRFToken"] = this.csrf;
      init.body = JSON.stringify(body);
    }
    const response = await this.fetch(this.apiBase + path, init);
    let data = null;
    try {
      data = await response.json();
    } catch {
      data = { detail: `HTTP ${response.status}` };
    }
    return { ok: response.ok, status: response.status, data };
  }

  /**
   * Take the server's session as the truth: nothing is pending any more.
   * @param {any} session
   * @param {(n: number) => After} stateAfter the page's state after n pending actions
   * @param {unknown} base the session's verified state
   */
  adopt(session, stateAfter, base) {
    this.session = session;
    this.verified = session.actions_verified;
    this.pending = [];
    this.stateAfter = stateAfter;
    this.base = base;
    this.tokens = session.move_budget ? session.move_budget.available : this.budget().burst;
    this.tokensAt = this.now();
  }

  budget() {
    const b = (this.session && this.session.move_budget) || {};
    return { burst: Math.max(1, b.burst || 40), perSecond: b.per_second || 3 };
  }

  refill() {
    const { burst, perSecond } = this.budget();
    const now = this.now();
    this.tokens = Math.min(burst, this.tokens + perSecond * PACE * Math.max(0, now - this.tokensAt));
    this.tokensAt = now;
  }

  /** Flush again in `seconds` (once). @param {number} seconds */
  later(seconds) {
    if (this.retry) return;
    this.retry = this.setTimer(() => {
      this.retry = null;
      this.flush();
    }, Math.max(500, seconds * 1000));
  }

  /** @param {Action} action */
  push(action) {
    this.pending.push(action);
  }

  get idle() {
    return Boolean(this.session) && !this.sending && this.pending.length === 0;
  }

  /**
   * Send what waits, if nothing is in flight. Resolves when this batch is answered.
   * @param {{keepalive?: boolean}} [options]
   * @returns {Promise<void>}
   */
  async flush(options = {}) {
    if (this.sending || !this.session || this.pending.length === 0) return;
    const { burst, perSecond } = this.budget();
    this.refill();
    const room = Math.min(burst, Math.floor(this.tokens));
    if (room < 1) {
      this.on.onStatus?.(`${this.pending.length} moves waiting…`, "");
      this.later((1 - this.tokens) / (perSecond * PACE));
      return;
    }
    this.sending = true;
    const batch = this.pending.slice(0, room);
    const session = this.session;
    const after = this.stateAfter(batch.length); // a copy: later moves change the page's state
    const body = { seed: session.seed, start: this.verified, actions: batch, digest: after.digest };
    this.on.onStatus?.(`Verifying ${batch.length} move${batch.length === 1 ? "" : "s"}…`, "");
    let resync = "";
    try {
      const res = await this.api(`sessions/${session.id}/moves/`, body, options);
      if (this.session !== session) return; // a new game meanwhile: this answer is old news
      if (res.ok) {
        this.pending.splice(0, batch.length);
        this.base = after.state;
        // spent; what refilled while the request ran is not counted (the server's bucket
        // restarts when it records the batch)
        this.tokens -= batch.length;
        this.tokensAt = this.now();
        this.verified = res.data.actions_verified;
        session.status = res.data.status;
        this.on.onVerified?.(res.data);
        this.on.onStatus?.(
          this.pending.length ? `${this.pending.length} moves waiting…` : "All moves verified ✓",
          "ok",
        );
        if (this.pending.length) {
          const want = Math.min(this.pending.length, burst);
          this.later(Math.max(0, want - this.tokens) / (perSecond * PACE));
        }
      } else if (res.status === 429 && res.data && res.data.code === "too_fast") {
        this.on.onStatus?.(`${this.pending.length} moves waiting…`, "");
        this.tokens = 0;
        this.tokensAt = this.now();
        this.later(batch.length / (perSecond * PACE));
      } else if (res.status >= 400 && res.status < 500) {
        resync = (res.data && res.data.detail) || "The server refused these moves.";
      } else {
        this.on.onStatus?.("The server is not answering; your moves will be sent again.", "err");
      }
    } catch {
      this.on.onStatus?.("Offline? Your moves will be sent again.", "err");
    } finally {
      this.sending = false;
    }
    if (resync) {
      await this.resync(resync);
      return;
    }
    // a level end or "next" played while this batch was in flight goes at once
    const last = this.pending[this.pending.length - 1];
    if (last && !options.keepalive && (last.type === "next" || this.urgent)) await this.flush();
  }

  /**
   * Fetch the server's verified session and hand it to the page.
   * @param {string} reason
   */
  async resync(reason) {
    if (!this.session) return;
    const res = await this.api(`sessions/${this.session.id}/`);
    if (!res.ok) {
      this.on.onGone?.();
      return;
    }
    this.on.onResync?.(res.data, reason);
  }
}
