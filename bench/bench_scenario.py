"""Benchmark: scenario wall time per 100 robot actions (bottles, glove; quick sizes),
next to the bare simulation of the same actions without the platform, in the same run.

    MUJOCO_GL=egl python bench/bench_scenario.py [--players 4] [--seed 0] [--repeat 1]

It makes a scratch database (SQLite in a temporary folder; with ``DATABASE_URL`` set to a
PostgreSQL server, a scratch database there, dropped at the end), migrates it and runs
``manage.py run_scenario NAME --quick`` for each scenario (in-process HTTP server,
simulated players over the real API, the robot acting on its claimed jobs). For each it
prints, per 100 robot actions (bottle sorts; grips):

* **scenario**: the whole command (demo data, players signing up and training, the robot
  asking, people playing, jobs claimed, outcomes reported);
* **robot loop**: the robot's run on the platform only (asking, sorting or gripping,
  waiting for the crowd's answers in real time, claiming jobs);
* **bare**: the same scene and actions simulated without the platform (unsure objects
  guessed; for the glove, the true-label and guessed grips), timed here;

and the ratios to the bare simulation. The waiting for people dominates the robot
loop: the number says how much a robot's work slows down when it asks people, at the
quick sizes and the players' pace (the server's ``TILEGAME_ACTION_BURST`` /
``TILEGAME_ACTIONS_PER_SECOND``). Not a timed test; about a minute.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import secrets
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def scratch_database() -> tuple[str, Any, str]:
    """Point Django at a scratch database; returns (description, clean-up, var folder)."""
    folder = tempfile.TemporaryDirectory(prefix="bench-scenario-")
    os.environ["VAR_DIR"] = folder.name
    url = os.environ.get("DATABASE_URL", "")
    if url.startswith(("postgres://", "postgresql://")):
        import psycopg

        name = f"bench_scenario_{secrets.token_hex(4)}"
        with psycopg.connect(url, autocommit=True, connect_timeout=5) as conn:
            conn.execute(f'CREATE DATABASE "{name}"')
        base, _, _ = url.rpartition("/")
        os.environ["DATABASE_URL"] = f"{base}/{name}"

        def drop() -> None:
            from django.db import connections

            connections.close_all()
            with psycopg.connect(url, autocommit=True, connect_timeout=5) as conn:
                conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
            folder.cleanup()

        return f"PostgreSQL (scratch database {name})", drop, folder.name
    os.environ["DATABASE_URL"] = f"sqlite:///{folder.name}/bench.sqlite3"
    return "SQLite (temporary file)", folder.cleanup, folder.name


def setup_django() -> None:
    os.environ.setdefault("DJANGO_SETTINGS_MODULE", "crowdplatform.settings")
    os.environ.pop("REDIS_URL", None)  # tasks eager in this process, local cache
    import django

    django.setup()
    from django.core.management import call_command

    call_command("migrate", verbosity=0)


def bare(name: str, seed: int) -> tuple[int, float]:
    """(actions, wall seconds) of the scenario's robot without the platform."""
    if name == "bottles":
        from robots.scenarios import bottles

        n = bottles.sizes(_quick_ctx())["bottles"]
        report, wall = bottles.sort_without_people(int(n), seed)
        return report.actions, wall
    from robots.scenarios import glove

    kinds = glove.object_kinds(int(glove.sizes(_quick_ctx())["objects"]), seed)
    truth, guess, wall = glove.grip_alone(kinds, seed)
    return len(truth) + len(guess), wall


def _quick_ctx() -> Any:
    from robots.scenarios.base import ScenarioContext

    return ScenarioContext(base_url="", robot_token="", out_dir=Path("."), quick=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--players", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=1, help="runs per scenario")
    parser.add_argument("--scenarios", default="bottles,glove", help="comma-separated")
    args = parser.parse_args()
    description, cleanup, var = scratch_database()
    try:
        setup_django()
        from django.core.management import call_command

        print(f"Scenario wall time per 100 robot actions (quick sizes), {description}")
        print(f"  players {args.players}, seed {args.seed}, runs {args.repeat}\n")
        head = f"  {'scenario':<9}{'actions':>8}{'whole cmd':>12}{'robot loop':>12}{'bare':>10}"
        print(head + f"{'cmd/bare':>11}{'loop/bare':>11}")
        for name in args.scenarios.split(","):
            for run in range(args.repeat):
                out = Path(var) / f"{name}-{run}"
                started = time.perf_counter()
                call_command(
                    "run_scenario",
                    name,
                    "--quick",
                    "--players",
                    str(args.players),
                    "--seed",
                    str(args.seed),
                    "--out",
                    str(out),
                    stdout=io.StringIO(),
                    stderr=io.StringIO(),
                )
                whole = time.perf_counter() - started
                report = json.loads((out / "report.json").read_text())["report"]
                actions = int(report["actions"]["with_people"])
                loop = float(report["wall_seconds"]["with_people"])
                bare_actions, bare_wall = bare(name, args.seed)
                per = 100.0 / max(actions, 1)
                bare_per = bare_wall * 100.0 / max(bare_actions, 1)
                print(
                    f"  {name:<9}{actions:>8}{whole * per:>11.1f}s{loop * per:>11.1f}s"
                    f"{bare_per:>9.2f}s{whole * per / bare_per:>10.0f}x"
                    f"{loop * per / bare_per:>10.0f}x"
                )
                if os.environ.get("BENCH_VERBOSE"):
                    print(json.dumps({k: report[k] for k in ("jobs", "players")}, indent=1))
                jobs = report["jobs"]
                print(
                    f"  {'':<9}asked {jobs['requests']}, jobs claimed {jobs['jobs_claimed']}, "
                    f"request → job {(jobs['request_to_job_s'] or {}).get('mean', 0):.1f} s mean"
                )
    finally:
        cleanup()


if __name__ == "__main__":
    main()
