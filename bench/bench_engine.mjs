// Node half of bench/bench_engine.py: replay the same games with engine.js.
//   node bench/bench_engine.mjs GAMES.json [cpu|wall]
// GAMES.json: {"batch": n, "games": [{seed, tiles, level, actions, saved: [state text]}]},
// saved[k] being the state before actions[k * n .. (k + 1) * n].
// After a JIT warm-up it prints one JSON line, per game: the final digest, the digest after
// every batch (the server's step: restore the state text, replay the batch, digest, save)
// and the cost of one digest. Then, for every line read on stdin, it times one pass and
// prints one JSON line, per game: the whole game's replay cost per action and each batch's
// verification time. Times are the process's CPU time (user + system; default) or wall time.
import { readFileSync } from "node:fs";
import { createInterface } from "node:readline";

import * as engine from "../static/tilegame/engine.js";

const { batch, games } = JSON.parse(readFileSync(process.argv[2], "utf8"));
const wall = process.argv[3] === "wall";

function timed(fn) { // ns
  if (wall) {
    const t0 = process.hrtime.bigint();
    fn();
    return Number(process.hrtime.bigint() - t0);
  }
  const t0 = process.cpuUsage();
  fn();
  const d = process.cpuUsage(t0);
  return (d.user + d.system) * 1000;
}

function verify(game, saved, actions) {
  const [state] = engine.replay(game.seed, game.tiles, actions, game.level, engine.stateFromJson(saved));
  return [engine.digest(state), engine.stateToJson(state)];
}

const slice = (game, k) => game.actions.slice(k * batch, (k + 1) * batch);
const replayAll = (game) => engine.replay(game.seed, game.tiles, game.actions, game.level);

function onePass() {
  return games.map((game) => ({
    per_action_us: timed(() => replayAll(game)) / 1000 / game.actions.length,
    batch_ms: game.saved.map((saved, k) => timed(() => verify(game, saved, slice(game, k))) / 1e6),
  }));
}

for (let k = 0; k < 3; k++) onePass(); // warm up the JIT
const outcome = games.map((game) => {
  const [state] = replayAll(game);
  const n = 200;
  let ns = Infinity;
  for (let r = 0; r < 10; r++) {
    ns = Math.min(ns, timed(() => {
      for (let k = 0; k < n; k++) engine.digest(state);
    }));
  }
  return {
    digest: engine.digest(state),
    batch_digests: game.saved.map((saved, k) => verify(game, saved, slice(game, k))[0]),
    digest_us: ns / n / 1000,
  };
});
process.stdout.write(JSON.stringify(outcome) + "\n");
for await (const _ of createInterface({ input: process.stdin })) {
  process.stdout.write(JSON.stringify(onePass()) + "\n");
}
