// engine.js against the shared vectors written from engine.py (tools/make_vectors.py), plus
// the generator's known outputs. Run with `node --test tests/js/`.
import assert from "node:assert/strict";
import { readdirSync, readFileSync } from "node:fs";
import { test } from "node:test";

import * as engine from "../../static/tilegame/engine.js";

const dir = new URL("../vectors/", import.meta.url);
const vectors = readdirSync(dir)
  .filter((f) => f.endsWith(".json"))
  .sort()
  .map((f) => JSON.parse(readFileSync(new URL(f, dir), "utf8")));
const scenarios = vectors.filter((v) => v.steps);
const generator = vectors.find((v) => v.name === "generator");

test("the vectors cover shuffles, boosters, errors, matches and level ends", () => {
  assert.ok(scenarios.length >= 5);
  const events = new Set();
  const kinds = new Set();
  for (const v of scenarios) {
    for (const { result } of v.steps) {
      result.events.forEach((e) => events.add(e));
      kinds.add(result.kind);
      if (result.match) kinds.add("match");
      if (result.reason) kinds.add(result.reason);
    }
  }
  for (const e of ["reshuffled", "regenerated", "repaired", "level_cleared", "level_lost", "level_started"]) {
    assert.ok(events.has(e), e);
  }
  for (const k of ["clear", "error", "booster", "next", "match", "mixed_attributes", "too_many_unknown"]) {
    assert.ok(kinds.has(k), k);
  }
});

test("Mulberry32 gives the published outputs", () => {
  assert.deepEqual(engine.generatorOutputs(0, 3), [1144304738, 1416247, 958946056]);
  assert.deepEqual(engine.generatorOutputs(42, 3), [2581720956, 1925393290, 3661312704]);
  for (const { seed, outputs } of generator.outputs) {
    assert.deepEqual(engine.generatorOutputs(seed, outputs.length), outputs, `seed ${seed}`);
  }
});

test("below(n) draws the same indices as engine.py", () => {
  for (const { seed, n, draws } of generator.below) {
    let s = seed;
    const got = draws.map(() => {
      const [next, u] = engine.mulberry32(s);
      s = next;
      return Math.floor((u * n) / 4294967296);
    });
    assert.deepEqual(got, draws, `seed ${seed} n ${n}`);
    assert.ok(got.every((d) => d >= 0 && d < n));
  }
});

test("SHA-256, scoring and the level table match engine.py", () => {
  for (const { text, hex } of generator.sha256) assert.equal(engine.sha256Hex(text), hex);
  for (const { length, matched, points } of generator.chain_points) {
    assert.equal(engine.chainPoints(length, matched), points);
  }
  for (const info of generator.levels) assert.deepEqual(engine.levelInfo(info.level), info);
});

for (const v of scenarios) {
  test(`vector ${v.name}: every step gives engine.py's result and digest`, () => {
    const state = engine.newGame(v.seed, v.tiles, v.level);
    assert.equal(engine.stateToJson(state), engine.canonicalJson(v.initial.state));
    assert.equal(engine.digest(state), v.initial.digest);
    v.actions.forEach((action, k) => {
      const result = engine.apply(state, action);
      assert.deepEqual(result, v.steps[k].result, `action ${k}`);
      assert.equal(engine.digest(state), v.steps[k].digest, `digest after action ${k}`);
    });
    assert.deepEqual(state, v.final.state);
    assert.equal(engine.digest(state), v.final.digest);
  });

  test(`vector ${v.name}: replay() and incremental replay reach the final digest`, () => {
    const [full, results] = engine.replay(v.seed, v.tiles, v.actions, v.level);
    assert.equal(engine.digest(full), v.final.digest);
    assert.deepEqual(results, v.steps.map((s) => s.result));
    const half = Math.floor(v.actions.length / 2);
    const [mid] = engine.replay(v.seed, v.tiles, v.actions.slice(0, half), v.level);
    const restored = engine.stateFromJson(engine.stateToJson(mid));
    const [end, rest] = engine.replay(v.seed, v.tiles, v.actions.slice(half), v.level, restored);
    assert.equal(engine.digest(end), v.final.digest);
    assert.deepEqual(rest, v.steps.slice(half).map((s) => s.result));
    assert.equal(engine.digest(restored), engine.digest(mid), "replay must not touch fromState");
  });

  if (v.illegal.length) {
    test(`vector ${v.name}: illegal actions are refused with engine.py's codes`, () => {
      for (const { after, action, code } of v.illegal) {
        const [state] = engine.replay(v.seed, v.tiles, v.actions.slice(0, after), v.level);
        const before = engine.digest(state);
        assert.throws(() => engine.apply(state, action), (e) => e instanceof engine.ReplayError && e.code === code, code);
        assert.equal(engine.digest(state), before, `${code} changed the state`);
        const list = [...v.actions.slice(0, after), action];
        assert.throws(() => engine.replay(v.seed, v.tiles, list, v.level), (e) => e.code === code && e.index === after);
      }
    });
  }
}

test("a player error changes nothing but the error count", () => {
  const v = scenarios.find((s) => s.name === "training");
  const k = v.steps.findIndex((s) => s.result.kind === "error");
  const [before] = engine.replay(v.seed, v.tiles, v.actions.slice(0, k), v.level);
  const after = engine.copyState(before);
  engine.apply(after, v.actions[k]);
  assert.deepEqual({ ...after, errors: after.errors - 1, moves: after.moves - 1 }, before);
});

test("a tampered seed or tile set does not replay to the recorded digest", () => {
  const v = scenarios.find((s) => s.name === "random_play");
  let outcome;
  try {
    const [state] = engine.replay(v.seed + 1, v.tiles, v.actions, v.level);
    outcome = engine.digest(state);
  } catch (e) {
    assert.ok(e instanceof engine.ReplayError);
    outcome = e.code;
  }
  assert.notEqual(outcome, v.final.digest);
  const [mid] = engine.replay(v.seed, v.tiles, v.actions.slice(0, 3), v.level);
  assert.throws(() => engine.replay(v.seed + 1, v.tiles, [], v.level, mid), (e) => e.code === "state_mismatch");
  assert.throws(() => engine.replay(v.seed, [...v.tiles, 0], [], v.level, mid), (e) => e.code === "state_mismatch");
});

test("stateFromJson refuses a damaged state", () => {
  const [state] = engine.replay(scenarios[0].seed, scenarios[0].tiles, [], scenarios[0].level);
  const text = engine.stateToJson(state);
  for (const bad of [
    "{", text.replace('"v":1', '"v":2'), text.replace('"errors":0', '"errors":-1'),
    text.replace('"board":[', '"board":[999,'), text.replace('"level":', '"extra":1,"level":'),
  ]) {
    assert.throws(() => engine.stateFromJson(bad), (e) => e.code === "bad_state", bad.slice(0, 40));
  }
});

test("boundaries: a booster costing exactly the score is affordable, the exact target clears", () => {
  const state = engine.newGame(21, [0, 0, 1, 1, 2, 2, -1], 5);
  state.score = 20;
  const tile = state.board[0];
  const result = engine.apply(state, { type: "booster", name: "remove", tile });
  assert.equal(result.points, -20);
  assert.equal(state.score, 0);
  assert.ok(result.cells.some(([c, r]) => c === 0 && r === 0));
  const near = engine.newGame(3, [0, 0, 1, 1], 1);
  near.score = engine.levelInfo(1).target - 30;
  const cells = engine.validChains(near, 1)[0];
  assert.deepEqual(engine.apply(near, { type: "chain", cells }).events, ["level_cleared"]);
  assert.equal(near.phase, engine.CLEARED);
});
