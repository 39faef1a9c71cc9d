// Node half of bench/bench_engine.py: replay the same action list with engine.js.
//   node bench/bench_engine.mjs ACTIONS.json [repeats]
// Prints one JSON line: per-action replay cost, per-digest cost, final digest.
import { readFileSync } from "node:fs";

import * as engine from "../static/tilegame/engine.js";

const game = JSON.parse(readFileSync(process.argv[2], "utf8"));
const repeats = Number(process.argv[3] || 5);
const run = () => engine.replay(game.seed, game.tiles, game.actions, game.level);

for (let k = 0; k < 2; k++) run(); // warm up the JIT
let best = Infinity;
let state;
for (let k = 0; k < repeats; k++) {
  const t0 = process.hrtime.bigint();
  [state] = run();
  best = Math.min(best, Number(process.hrtime.bigint() - t0));
}
const d0 = process.hrtime.bigint();
const n = 2000;
for (let k = 0; k < n; k++) engine.digest(state);
const digestNs = Number(process.hrtime.bigint() - d0) / n;
process.stdout.write(JSON.stringify({
  per_action_us: best / 1000 / game.actions.length,
  digest_us: digestNs / 1000,
  digest: engine.digest(state),
}) + "\n");
