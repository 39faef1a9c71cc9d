// The game page's batching (static/tilegame/game/net.js) under node with a fake fetch.
import assert from "node:assert/strict";
import { test } from "node:test";

import { MoveSender } from "../../static/tilegame/game/net.js";

// A fake server: records requests, answers with the given replies in order (or the default).
function fakeServer(replies = [], fallback = { status: 200, body: null }) {
  const calls = [];
  const queue = [...replies];
  const fetch = async (url, init) => {
    const body = init.body ? JSON.parse(init.body) : undefined;
    calls.push({ url, method: init.method, body, headers: init.headers });
    let reply = queue.shift() || fallback;
    if (typeof reply === "function") reply = reply(body, url);
    if (reply.throws) throw new TypeError("Failed to fetch");
    return {
      ok: reply.status >= 200 && reply.status < 300,
      status: reply.status,
      json: async () => {
        if (reply.body === undefined) throw new SyntaxError("no JSON");
        return reply.body;
      },
    };
  };
  return { fetch, calls };
}

const session = () => ({ id: 7, seed: 99, actions_verified: 4, status: "active" });
const verified = (body) => ({
  status: 200,
  body: { actions_verified: body.start + body.actions.length, status: "active", total: 10 },
});

function sender(server, events = []) {
  const s = new MoveSender({
    fetch: server.fetch,
    api: "/api/v1/game/",
    csrf: "tok",
    onVerified: (d) => events.push(["verified", d.actions_verified]),
    onResync: (p, why) => events.push(["resync", p.actions_verified, why]),
    onGone: () => events.push(["gone"]),
    onStatus: () => {},
  });
  s.adopt(session(), (n) => ({ digest: n === s.pending.length ? "digest-now" : `digest-after-${n}`, state: n }), 0);
  return s;
}

test("a batch carries seed, start, the unverified actions and the page's digest", async () => {
  const server = fakeServer([verified]);
  const s = sender(server);
  s.push({ type: "chain", cells: [[0, 0], [1, 0], [2, 0]] });
  s.push({ type: "next" });
  await s.flush();
  assert.equal(server.calls.length, 1);
  const call = server.calls[0];
  assert.equal(call.url, "/api/v1/game/sessions/7/moves/");
  assert.equal(call.method, "POST");
  assert.equal(call.headers["X-CSRFToken"], "tok");
  assert.deepEqual(call.body, {
    seed: 99,
    start: 4,
    actions: [{ type: "chain", cells: [[0, 0], [1, 0], [2, 0]] }, { type: "next" }],
    digest: "digest-now",
  });
  assert.equal(s.verified, 6);
  assert.equal(s.pending.length, 0);
  assert.ok(s.idle);
});

test("moves played while a batch is in flight wait for the next one, from the new start", async () => {
  let release;
  const gate = new Promise((r) => (release = r));
  const server = fakeServer([
    () => verified({ start: 4, actions: [1] }),
    verified,
  ]);
  const slowFetch = async (url, init) => {
    await gate;
    return server.fetch(url, init);
  };
  const s = new MoveSender({ fetch: slowFetch, api: "/g/", csrf: "t" });
  s.adopt(session(), () => ({ digest: "d", state: null }), null);
  s.push({ type: "chain", cells: [] });
  const first = s.flush();
  s.push({ type: "booster", name: "shuffle" });
  await s.flush(); // one in flight: this call sends nothing
  release();
  await first;
  assert.equal(server.calls.length, 1);
  assert.equal(s.pending.length, 1);
  await s.flush();
  assert.equal(server.calls.length, 2);
  assert.equal(server.calls[1].body.start, 5);
  assert.deepEqual(server.calls[1].body.actions, [{ type: "booster", name: "shuffle" }]);
});

test("a refusal takes the server's verified session back", async () => {
  const events = [];
  const server = fakeServer([
    { status: 400, body: { detail: "digest_mismatch", code: "digest_mismatch" } },
    { status: 200, body: { ...session(), actions_verified: 4 } },
  ]);
  const s = sender(server, events);
  s.push({ type: "chain", cells: [] });
  await s.flush();
  assert.equal(server.calls[1].url, "/api/v1/game/sessions/7/");
  assert.equal(server.calls[1].method, "GET");
  assert.deepEqual(events, [["resync", 4, "digest_mismatch"]]);
});

test("a 5xx or no network keeps the moves and sends them again", async () => {
  const server = fakeServer([{ status: 503, body: { detail: "busy" } }, { throws: true }, verified]);
  const s = sender(server);
  s.push({ type: "chain", cells: [] });
  await s.flush();
  assert.equal(s.pending.length, 1);
  await s.flush();
  assert.equal(s.pending.length, 1);
  await s.flush();
  assert.equal(s.pending.length, 0);
  assert.equal(server.calls.length, 3);
  assert.deepEqual(server.calls[2].body, server.calls[0].body); // the same batch, nothing lost
});

test("a session the server no longer has is reported, not retried forever", async () => {
  const events = [];
  const server = fakeServer([{ status: 409, body: { detail: "finished" } }, { status: 404, body: {} }]);
  const s = sender(server, events);
  s.push({ type: "next" });
  await s.flush();
  assert.deepEqual(events, [["gone"]]);
});

test("nothing is sent when nothing waits", async () => {
  const server = fakeServer();
  const s = sender(server);
  await s.flush();
  assert.equal(server.calls.length, 0);
});

test("an answer for the previous game does not touch the new one", async () => {
  let release;
  const gate = new Promise((r) => (release = r));
  const server = fakeServer([verified]);
  const s = new MoveSender({
    fetch: async (u, i) => {
      await gate;
      return server.fetch(u, i);
    },
    api: "/g/",
    csrf: "t",
  });
  s.adopt(session(), () => ({ digest: "d", state: null }), null);
  s.push({ type: "next" });
  const inflight = s.flush();
  s.adopt({ id: 8, seed: 1, actions_verified: 0, status: "active" }, () => ({ digest: "d2", state: null }), null);
  release();
  await inflight;
  assert.equal(s.verified, 0);
  assert.equal(s.session.id, 8);
});


test("a batch never holds more than the move budget; the rest goes when it has refilled", async () => {
  const server = fakeServer([verified, verified]);
  let clock = 0;
  const timers = [];
  const s = new MoveSender({
    fetch: server.fetch,
    api: "/g/",
    csrf: "t",
    now: () => clock,
    setTimer: (f, ms) => timers.push({ f, at: clock + ms / 1000 }),
  });
  const budgetSession = { ...session(), move_budget: { burst: 3, per_second: 1, available: 3 } };
  s.adopt(budgetSession, (n) => ({ digest: `after-${n}`, state: `state-${n}` }), "base");
  for (let i = 0; i < 5; i++) s.push({ type: "chain", cells: [[i, 0]] });
  await s.flush();
  assert.equal(server.calls.length, 1);
  assert.equal(server.calls[0].body.actions.length, 3); // the budget, not the queue
  assert.equal(server.calls[0].body.digest, "after-3"); // the digest after those three
  assert.equal(s.base, "state-3");
  assert.equal(s.pending.length, 2);
  assert.equal(timers.length, 1); // a flush is planned for when two tokens are back
  clock = timers[0].at;
  timers[0].f();
  await new Promise((r) => setImmediate(r));
  assert.equal(server.calls.length, 2);
  assert.equal(server.calls[1].body.start, 7);
  assert.equal(server.calls[1].body.actions.length, 2);
});

test("a 429 too_fast keeps the moves and tries again later", async () => {
  const timers = [];
  const server = fakeServer([{ status: 429, body: { detail: "too fast", code: "too_fast" } }, verified]);
  const s = new MoveSender({ fetch: server.fetch, api: "/g/", csrf: "t", setTimer: (f) => timers.push(f) });
  s.adopt({ ...session(), move_budget: { burst: 40, per_second: 3, available: 40 } }, (n) => ({ digest: "d", state: n }), 0);
  s.push({ type: "chain", cells: [] });
  await s.flush();
  assert.equal(s.pending.length, 1);
  assert.equal(server.calls.length, 1);
  assert.equal(timers.length, 1);
});
