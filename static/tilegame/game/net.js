// @ts-check
// Proof of Play on the wire: the game page's moves go to the server in batches.
//
//   * a batch is {seed, start, actions, digest}: the actions the server has not verified
//     yet, from `start` (the number it has verified), and the page's digest after them;
//   * one batch is in flight at a time; actions played meanwhile wait for the next one;
//   * a 2xx verifies the batch; a 4xx means the server does not share this history, so the
//     page takes the server's verified session back (resync); a 5xx or a network error
//     keeps the actions and they are sent again with the next flush.
//
// Nothing here touches the DOM: the page passes `fetch` and callbacks, so the batching is
// tested under node with a fake fetch (tests/js/game_net.test.mjs).

/**
 * @typedef {{type: string, [key: string]: unknown}} Action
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
   * @param {{fetch: typeof fetch, api: string, csrf: string} & Callbacks} options
   */
  constructor({ fetch, api, csrf, ...callbacks }) {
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
    /** @type {() => string} */
    this.digestOf = () => "";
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
   * @param {() => string} digestOf the page's digest of its local state, now
   */
  adopt(session, digestOf) {
    this.session = session;
    this.verified = session.actions_verified;
    this.pending = [];
    this.digestOf = digestOf;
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
    this.sending = true;
    const batch = this.pending.slice();
    const session = this.session;
    const body = { seed: session.seed, start: this.verified, actions: batch, digest: this.digestOf() };
    this.on.onStatus?.(`Verifying ${batch.length} move${batch.length === 1 ? "" : "s"}…`, "");
    let resync = "";
    try {
      const res = await this.api(`sessions/${session.id}/moves/`, body, options);
      if (this.session !== session) return; // a new game meanwhile: this answer is old news
      if (res.ok) {
        this.pending.splice(0, batch.length);
        this.verified = res.data.actions_verified;
        session.status = res.data.status;
        this.on.onVerified?.(res.data);
        this.on.onStatus?.(
          this.pending.length ? `${this.pending.length} moves waiting…` : "All moves verified ✓",
          "ok",
        );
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
