"""Verified move submissions per second through gunicorn + PostgreSQL, against a trivial
authenticated endpoint (``GET /api/v1/me/``) on the same server in the same run (not a test).

    python bench/bench_game_http.py [--requests 600] [--threads 4] [--batch 6] [--workers 2]
                                    [--rounds 6] [--no-matches] [--async-commit]

It creates a scratch PostgreSQL database (``BENCH_POSTGRES_URL``, default
``postgres://postgres@127.0.0.1:5432/postgres``, names the server to connect to), migrates
it, adds an attribute group with ground truth and open label requests, and one player per
client thread, trained to level 3 so that sessions hold unknown tiles and submissions
record real matches (``--no-matches``: the bots avoid unknown tiles, which measures the
verification alone). Then it starts gunicorn on a free loopback port (``--workers`` sync
workers, DEBUG off, API throttles raised so they do not cap either side) and, with
``--threads`` concurrent clients, each logged in with a session cookie and CSRF token:

1. ``GET /api/v1/me/`` ``--requests`` times in all;
2. ``POST /api/v1/game/sessions/{id}/moves/`` ``--requests`` times in all (the two take
   turns in ``--rounds`` rounds, so that a change in the machine's load weighs on both
   alike), each a batch of
   ``--batch`` new actions played by a bot with ``tilegame.engine`` (as the page does with
   engine.js), with the digest after them. The server replays each batch from its stored
   state, records matches through ``matches_record``, and must accept every one (200,
   ``accepted == batch``). Sessions are back-dated an hour so the plausibility limit
   (actions per second since the session began) does not refuse the bot's pace.

It prints both rates, the ratio and median latencies, then stops gunicorn and drops the
database. Without a reachable PostgreSQL it says so and exits 0.

A verified batch is one write transaction, so its commit waits for the WAL to reach the
disk (``GET /api/v1/me/`` writes nothing). ``--async-commit`` sets
``synchronous_commit = off`` on the scratch database to show how much of the gap that
wait is on this machine (an experiment only: the platform commits synchronously).
"""

from __future__ import annotations

import argparse
import os
import random
import secrets
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
PASSWORD = "bench-Pass-4-game"  # noqa: S105 (a throwaway user in a scratch database)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def admin_connect(url: str):
    import psycopg

    return psycopg.connect(url, autocommit=True, connect_timeout=3)


def scratch_url(admin_url: str, name: str) -> str:
    base, _, _ = admin_url.rpartition("/")
    return f"{base}/{name}"


def prepare(threads: int) -> list[dict[str, Any]]:
    """Migrate the scratch database and create the data; return one record per player."""
    import django

    os.environ.setdefault("DJANGO_SETTINGS_MODULE", "crowdplatform.settings")
    django.setup()
    from django.core.management import call_command

    call_command("migrate", verbosity=0)
    import io

    from django.contrib.auth import get_user_model
    from PIL import Image

    from crowdplatform.accounts.models import WorkerProfile
    from crowdplatform.accounts.services import robot_client_create
    from crowdplatform.labels import services
    from tilegame.models import PlayerStats

    def png(colour) -> bytes:
        out = io.BytesIO()
        img = Image.new("RGB", (96, 96), colour)
        img.putpixel((0, 0), (255, 255, 255))
        img.save(out, format="PNG")
        return out.getvalue()

    names = ["soft", "medium", "hard", "squishy", "rigid"]
    group = services.attribute_group_create(
        owner=None, name="stiffness", attributes=[(n, "") for n in names]
    )
    rng = random.Random(7)
    for k, name in enumerate(names):
        for j in range(6):
            colour = (40 * k + j, rng.randrange(256), rng.randrange(256))
            services.ground_truth_create(
                group=group, attribute=name, bbox=[4, 4, 80, 80], upload=png(colour)
            )
    owner = get_user_model().objects.create_user("bench-robot-owner", password=PASSWORD)
    client, _ = robot_client_create(name="bench-robot", owner=owner, verified=True)
    for j in range(2 * threads):
        image, _ = services.image_store(upload=png((250, j, 250 - j)), client=client)
        services.label_request_create(
            client=client, group=group, bbox=[0, 0, 64, 64], image=image, min_matches=10_000
        )
    players = []
    for t in range(threads):
        user = get_user_model().objects.create_user(f"bench-player-{t}", password=PASSWORD)
        WorkerProfile.objects.get_or_create(user=user, defaults={"display_name": f"Bench {t}"})
        PlayerStats.objects.create(player=user, level=3)
        players.append({"username": user.username})
    from django.db import connections

    connections.close_all()
    return players


def backdate_sessions() -> None:
    from datetime import timedelta

    from django.db import connections
    from django.utils import timezone

    from tilegame.models import GameSession

    GameSession.objects.update(created_at=timezone.now() - timedelta(hours=1))
    connections.close_all()


def login(base: str, username: str):
    import requests

    http = requests.Session()
    http.get(f"{base}/accounts/login/", timeout=10)
    response = http.post(
        f"{base}/accounts/login/",
        data={
            "username": username,
            "password": PASSWORD,
            "csrfmiddlewaretoken": http.cookies["csrftoken"],
        },
        headers={"Referer": f"{base}/accounts/login/"},
        timeout=10,
    )
    response.raise_for_status()
    assert "sessionid" in http.cookies, "login failed"
    http.headers["X-CSRFToken"] = http.cookies["csrftoken"]
    http.headers["Referer"] = f"{base}/play/"
    return http


class Bot:
    """Plays one session with engine.py and produces batches of new actions."""

    def __init__(self, payload: dict[str, Any], seed: int, matches: bool = True) -> None:
        from tilegame import engine

        self.engine = engine
        self.payload = payload
        self.codes, _ = engine.encode_tiles(payload["tiles"])
        self.state = engine.new_game(payload["seed"], self.codes, payload["start_level"])
        self.rng = random.Random(seed)
        self.verified = 0  # actions planned so far
        self.matches = matches

    def batch(self, n: int) -> tuple[list[dict[str, Any]], str]:
        engine = self.engine
        actions: list[dict[str, Any]] = []
        while len(actions) < n:
            if self.state.phase == engine.CLEARED:
                action: dict[str, Any] = {"type": "next"}
            else:
                chains = engine.valid_chains(self.state)
                if not self.matches:
                    board = self.state.board
                    known = [
                        ch
                        for ch in chains
                        if all(self.codes[board[r * engine.COLS + c]] >= 0 for c, r in ch)
                    ]
                    chains = known or chains
                action = {"type": "chain", "cells": self.rng.choice(chains)}
            engine.apply(self.state, action)
            actions.append(action)
        return actions, engine.digest(self.state)


def run_clients(threads: int, total: int, work) -> tuple[float, list[float]]:
    """Run ``work(thread_index, request_index)`` ``total`` times over ``threads`` threads."""
    per = [total // threads + (1 if t < total % threads else 0) for t in range(threads)]
    latencies: list[float] = []
    lock = threading.Lock()
    errors: list[BaseException] = []
    barrier = threading.Barrier(threads + 1)

    def loop(t: int) -> None:
        barrier.wait()
        for k in range(per[t]):
            t0 = time.perf_counter()
            try:
                work(t, k)
            except BaseException as exc:  # noqa: BLE001 - reported below
                errors.append(exc)
                return
            with lock:
                latencies.append(time.perf_counter() - t0)

    workers = [threading.Thread(target=loop, args=(t,)) for t in range(threads)]
    for w in workers:
        w.start()
    barrier.wait()
    t0 = time.perf_counter()
    for w in workers:
        w.join()
    elapsed = time.perf_counter() - t0
    if errors:
        raise errors[0]
    return elapsed, latencies


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=600, help="per endpoint, in all")
    parser.add_argument("--threads", type=int, default=4)
    parser.add_argument("--batch", type=int, default=6, help="actions per move submission")
    parser.add_argument("--workers", type=int, default=2, help="gunicorn sync workers")
    parser.add_argument(
        "--rounds", type=int, default=6, help="the endpoints take turns this many times"
    )
    parser.add_argument(
        "--no-matches", action="store_true", help="the bots never chain an unknown tile"
    )
    parser.add_argument(
        "--async-commit",
        action="store_true",
        help="synchronous_commit = off on the scratch database (how much is the WAL flush)",
    )
    args = parser.parse_args()
    if shutil.which("gunicorn") is None and not (Path(sys.executable).parent / "gunicorn").exists():
        print("gunicorn is not installed; skipped.")
        return 0
    admin_url = os.environ.get("BENCH_POSTGRES_URL", "postgres://postgres@127.0.0.1:5432/postgres")
    try:
        admin = admin_connect(admin_url)
    except Exception as exc:  # noqa: BLE001
        print(f"No PostgreSQL at {admin_url} ({exc.__class__.__name__}); skipped.")
        return 0
    name = f"bench_game_{secrets.token_hex(4)}"
    admin.execute(f'CREATE DATABASE "{name}"')
    if args.async_commit:
        admin.execute(f'ALTER DATABASE "{name}" SET synchronous_commit TO off')
    media = tempfile.mkdtemp(prefix="bench-game-media-")
    env = dict(os.environ)
    env.update(
        DATABASE_URL=scratch_url(admin_url, name),
        MEDIA_ROOT=media,
        DJANGO_ENV="development",
        DJANGO_DEBUG="0",
        API_THROTTLE_USER="10000000/min",
        API_THROTTLE_ANON="10000000/min",
    )
    env.pop("REDIS_URL", None)
    os.environ.update(
        {k: env[k] for k in ("DATABASE_URL", "MEDIA_ROOT", "DJANGO_ENV", "DJANGO_DEBUG")}
    )
    os.environ.pop("REDIS_URL", None)
    server = None
    try:
        print(f"preparing scratch database {name} ...")
        players = prepare(args.threads)
        port = free_port()
        base = f"http://127.0.0.1:{port}"
        gunicorn = str(Path(sys.executable).parent / "gunicorn")
        server = subprocess.Popen(
            [
                gunicorn,
                "crowdplatform.wsgi:application",
                "--bind",
                f"127.0.0.1:{port}",
                "--workers",
                str(args.workers),
                "--log-level",
                "warning",
            ],
            cwd=ROOT,
            env=env,
            start_new_session=True,
        )
        import requests

        for _ in range(100):
            try:
                if requests.get(f"{base}/healthz", timeout=1).status_code in (200, 503):
                    break
            except requests.RequestException:
                time.sleep(0.1)
        else:
            raise RuntimeError("gunicorn did not start")

        clients = [login(base, p["username"]) for p in players]
        bots: list[Bot] = []
        for t, http in enumerate(clients):
            response = http.post(f"{base}/api/v1/game/sessions/", json={}, timeout=30)
            assert response.status_code == 201, response.text
            bots.append(Bot(response.json(), seed=t, matches=not args.no_matches))
        backdate_sessions()
        for http in clients:  # warm up each worker's connections
            http.get(f"{base}/api/v1/me/", timeout=10).raise_for_status()

        def me(t: int, k: int) -> None:
            response = clients[t].get(f"{base}/api/v1/me/", timeout=30)
            assert response.status_code == 200, response.text

        # the bots play before the clock starts: the server's replay is timed, not theirs
        # each client's share of a round can round up: plan a few batches more than needed
        per = args.requests // args.threads + args.rounds + 1
        batches = []
        for bot in bots:
            planned = []
            for _ in range(per):
                start = bot.verified
                actions, digest = bot.batch(args.batch)
                bot.verified += len(actions)
                planned.append(
                    {
                        "seed": bot.payload["seed"],
                        "start": start,
                        "actions": actions,
                        "digest": digest,
                    }
                )
            batches.append(planned)

        played = [0] * args.threads  # batches each client has sent so far

        def moves(t: int, k: int) -> None:
            body = batches[t][played[t]]
            played[t] += 1
            response = clients[t].post(
                f"{base}/api/v1/game/sessions/{bots[t].payload['id']}/moves/", json=body, timeout=30
            )
            assert response.status_code == 200, response.text
            data = response.json()
            assert data["accepted"] == len(body["actions"]) and data["digest"] == body["digest"], (
                data
            )

        # the two endpoints take turns, so that a change in the machine's load during the
        # run (other processes) weighs on both alike
        me_time = mv_time = 0.0
        me_lat: list[float] = []
        mv_lat: list[float] = []
        rounds = max(1, min(args.rounds, args.requests // args.threads))
        for r in range(rounds):
            chunk = args.requests // rounds + (r < args.requests % rounds)
            elapsed, lat = run_clients(args.threads, chunk, me)
            me_time, me_lat = me_time + elapsed, me_lat + lat
            elapsed, lat = run_clients(args.threads, chunk, moves)
            mv_time, mv_lat = mv_time + elapsed, mv_lat + lat
        from django.db import connections

        from crowdplatform.labels.models import Match
        from tilegame.models import GameSession

        verified = sum(GameSession.objects.values_list("actions_verified", flat=True))
        recorded = Match.objects.count()
        connections.close_all()
        me_rate = args.requests / me_time
        mv_rate = args.requests / mv_time
        print(
            f"gunicorn {args.workers} workers, {args.threads} client threads, "
            f"{args.requests} requests per endpoint"
            + (", synchronous_commit off" if args.async_commit else "")
        )
        print(
            f"GET  /api/v1/me/                    {me_rate:8.1f} req/s  "
            f"median {1000 * statistics.median(me_lat):6.1f} ms"
        )
        print(
            f"POST /api/v1/game/sessions/{{id}}/moves/ {mv_rate:8.1f} req/s  "
            f"median {1000 * statistics.median(mv_lat):6.1f} ms  "
            f"({mv_rate * args.batch:.0f} verified actions/s, batches of {args.batch})"
        )
        print(f"ratio moves / me: {mv_rate / me_rate:.2f}")
        print(f"server verified {verified} actions; {recorded} matches recorded on label requests")
    finally:
        if server is not None:
            server.send_signal(signal.SIGTERM)  # the master stops its workers gracefully
            try:
                server.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(server.pid, signal.SIGKILL)
        try:
            from django.db import connections

            connections.close_all()
        except Exception:  # noqa: BLE001,S110 - Django may not be set up
            pass
        admin.execute(
            "SELECT pg_terminate_backend(pid) FROM pg_stat_activity WHERE datname = %s",
            (name,),
        )
        admin.execute(f'DROP DATABASE IF EXISTS "{name}"')
        admin.close()
        shutil.rmtree(media, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
