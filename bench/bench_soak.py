"""A bounded soak under faults: a production-like stack, a simulated crowd, a fault every
``--fault-every`` seconds, and at the end the count of what was served, what failed and
whether every webhook arrived (issue 9). Not a test; the figures go in the README.

    python bench/bench_soak.py [--minutes 10] [--players 8] [--robots 3] [--workers 4]
                               [--fault-every 30] [--sweep 15]

The stack it starts itself, on free loopback ports: a scratch PostgreSQL database
(``BENCH_POSTGRES_URL``, default ``postgres://postgres@127.0.0.1:5432/postgres``, names
the server), a ``redis-server`` of its own, gunicorn with 3 sync workers and
``DJANGO_ENV=production`` (a random ``DJANGO_SECRET_KEY``, TLS redirect off since there
is no proxy, so the load's cookie jars send the ``Secure`` cookies over loopback HTTP;
``SERVE_MEDIA`` on so the players can cut atlases), a Celery worker (prefork,
2 processes) and Celery beat (the sweeper every ``--sweep`` seconds). A webhook receiver
in this process records every ``webhook-id`` it is sent.

The load, in threads of this process, all over HTTP:

- ``--players`` simulated players (:class:`robots.sim.crowd_http.Member`, honest) sign up
  through the HTML form, play through the training levels, then play Proof-of-Play games
  whose unknown tiles are the robots' label requests;
- ``--robots`` robot clients (:class:`robots.client.Client`) keep a few label requests open
  each (``min_matches`` 2, a ``callback_url`` on the receiver) and poll them; the first
  also keeps a small ``rate`` campaign open (its ``callback_url`` on the receiver too);
- ``--workers`` HIT workers (:class:`robots.sim.crowd_http.HitWorker`) answer it through the
  worker pages.

The faults, in turn: the Celery worker killed with SIGKILL (its process group; a new one
starts 2 s later), Redis stopped and started again empty 3 s later, every PostgreSQL
backend of the app terminated (``pg_terminate_backend``).

After ``--minutes`` the load stops; the soak waits until no delivery is pending and no
campaign open (campaigns live a minute, beat finishes them), then prints: requests served and their status codes, errors
by kind (5xx and connection errors are failures, 503s are the outages answered as such,
4xx are refusals of the game's rules), what the database says happened (labels accepted,
assignments submitted, campaigns finished, each with a callback) against the delivery
rows and the distinct ``webhook-id``\\ s received, and the duplicates. Then it stops
everything and drops the database. Without PostgreSQL or ``redis-server`` it says so and
exits 0.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import random
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
ATTRIBUTES = ("soft", "medium", "hard")
GROUP = "soak-stiffness"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


# --- what every HTTP call of the load got ---------------------------------------------------


class Tally:
    """Responses by status and path kind, and exceptions by type (thread-safe)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.status: Counter[int] = Counter()
        self.errors: Counter[str] = Counter()

    def response(self, method: str, url: str, code: int) -> None:
        with self.lock:
            self.status[code] += 1
            if code >= 400:
                self.errors[f"{code} {method} {_path_kind(url)}"] += 1

    def exception(self, method: str, url: str, exc: BaseException) -> None:
        with self.lock:
            self.errors[f"{type(exc).__name__} {method} {_path_kind(url)}"] += 1


def _path_kind(url: str) -> str:
    """``/api/v1/game/sessions/12/moves/`` → ``/api/v1/game/sessions/{id}/moves/``."""
    path = "/" + url.split("//", 1)[-1].split("/", 1)[-1].split("?", 1)[0]
    parts = ["{id}" if p.isdigit() else p for p in path.split("/")]
    if len(parts) > 2 and parts[1] == "media":
        return "/media/..."
    return "/".join(parts)


TALLY = Tally()


class MissingRetryAfter(Exception):
    """A 503 without ``Retry-After`` (counted as a failure)."""


def count_every_request() -> None:
    """Every ``requests`` call of this process is counted (players, robots, workers)."""
    import requests.adapters

    send = requests.adapters.HTTPAdapter.send

    def counted(self, request, *args, **kwargs):
        try:
            response = send(self, request, *args, **kwargs)
        except Exception as exc:
            TALLY.exception(request.method, request.url, exc)
            raise
        TALLY.response(request.method, request.url, response.status_code)
        if response.status_code == 503 and "Retry-After" not in response.headers:
            TALLY.exception(request.method, request.url, MissingRetryAfter())
        return response

    requests.adapters.HTTPAdapter.send = counted


def secure_cookies_over_loopback() -> None:
    """Production marks the session and CSRF cookies ``Secure``; there is no TLS proxy
    here, so the load's cookie jars send them over loopback HTTP (as the proxy would)."""
    import http.cookiejar

    http.cookiejar.DefaultCookiePolicy.return_ok_secure = lambda self, cookie, request: True


# --- the webhook receiver --------------------------------------------------------------------


class Receiver:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.received: Counter[str] = Counter()
        self.events: dict[str, str] = {}
        receiver = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                self.rfile.read(int(self.headers.get("Content-Length") or 0))
                delivery_id = self.headers.get("webhook-id", "")
                with receiver.lock:
                    receiver.received[delivery_id] += 1
                    receiver.events[delivery_id] = self.headers.get("X-Crowdplatform-Event", "")
                time.sleep(0.05)  # a receiver that takes a moment: kills cut POSTs off
                self.send_response(200)
                self.send_header("Content-Length", "0")
                self.end_headers()

            def log_message(self, *args: object) -> None:
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        threading.Thread(target=self.server.serve_forever, daemon=True).start()
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/hook"


# --- processes -------------------------------------------------------------------------------


class Proc:
    """A subprocess in its own process group, logging to a file."""

    def __init__(self, name: str, argv: list[str], env: dict[str, str], log: Path) -> None:
        self.name, self.argv, self.env, self.log = name, argv, env, log
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        with self.log.open("ab") as out:
            self.process = subprocess.Popen(
                self.argv,
                cwd=ROOT,
                env=self.env,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )

    def signal(self, sig: int) -> None:
        if self.process is not None and self.process.poll() is None:
            os.killpg(self.process.pid, sig)

    def kill(self) -> None:
        self.signal(signal.SIGKILL)
        if self.process is not None:
            self.process.wait(timeout=10)
        self.process = None

    def stop(self) -> None:
        if self.process is None:
            return
        self.signal(signal.SIGTERM)
        try:
            self.process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.kill()
        self.process = None


class Redis(Proc):
    def __init__(self, port: int, log: Path) -> None:
        binary = shutil.which("redis-server") or "redis-server"
        argv = [binary, "--port", str(port), "--bind", "127.0.0.1", "--save", ""]
        super().__init__("redis", argv + ["--appendonly", "no"], dict(os.environ), log)
        self.port = port

    def start(self) -> None:
        import redis

        super().start()
        client = redis.Redis(port=self.port, socket_connect_timeout=0.5)
        for _ in range(200):
            try:
                client.ping()
                return
            except redis.exceptions.ConnectionError:
                time.sleep(0.05)
        raise RuntimeError("redis-server did not start")


# --- set-up in this process (the same database and media folder) ----------------------------


def prepare(args, receiver_url: str) -> tuple[list[str], Any]:
    """Migrate, collect static files, make the game group and the robot clients; returns
    the robots' tokens and the simulation's World (which knows the ground truth)."""
    import django

    os.environ.setdefault("DJANGO_SETTINGS_MODULE", "crowdplatform.settings")
    django.setup()
    from django.contrib.auth import get_user_model
    from django.core.management import call_command
    from django.db import connections

    call_command("migrate", verbosity=0)
    call_command("collectstatic", interactive=False, verbosity=0)
    from crowdplatform.accounts.services import robot_client_create
    from robots.learning.management.commands.simulate_crowd import sim_group_create

    _, world = sim_group_create(GROUP, attributes=ATTRIBUTES, per_attribute=6)
    owner = get_user_model().objects.create_user("soak-owner", password=secrets.token_hex(8))
    tokens = []
    for k in range(args.robots):
        client, raw = robot_client_create(name=f"soak-robot-{k}", owner=owner, verified=True)
        client.webhook_url = receiver_url
        client.save(update_fields=["webhook_url"])
        tokens.append(raw)
    connections.close_all()
    return tokens, world


# --- the load --------------------------------------------------------------------------------


class LockedWorld:
    """The simulation's World shared by robot and player threads."""

    def __init__(self, world) -> None:
        self.world = world
        self.lock = threading.Lock()

    def add(self, pixels, fact) -> None:
        with self.lock:
            self.world.add(pixels, fact)

    def recognise(self, pixels):
        with self.lock:
            return self.world.recognise(pixels)


def player_loop(member, stop: threading.Event) -> None:
    import requests

    while not stop.is_set() and member.web is None:
        try:
            member.sign_up()
        except requests.RequestException:
            time.sleep(1)
    while not stop.is_set():
        try:
            busy = member.tick(time.monotonic(), playing=member.trained)
        except (requests.RequestException, ValueError, KeyError, TypeError):
            member.game = None  # an outage mid-session: start a new one
            time.sleep(0.5)
            continue
        if not busy:
            time.sleep(0.05)


def robot_loop(client, world: LockedWorld, receiver_url: str, k: int, stop: threading.Event):
    import requests

    from robots.client import CrowdPlatformError
    from robots.sim.crowd import Fact, picture, picture_png

    rng = random.Random(f"soak-robot-{k}")
    open_ids: set[int] = set()
    while not stop.is_set():
        try:
            if len(open_ids) < 3:
                seed = rng.randrange(2**62)
                image = client.upload_image(io.BytesIO(picture_png(seed, 96)))
                answer = client.request_label(
                    attribute_group=GROUP,
                    bbox=[0, 0, 96, 96],
                    image_id=image["id"],
                    min_matches=2,
                    callback_url=receiver_url,
                )
                truth = ATTRIBUTES[rng.randrange(len(ATTRIBUTES))]
                world.add(picture(seed, 96), Fact(f"request:{answer['id']}", truth, "request"))
                open_ids.add(int(answer["id"]))
            for label_id in list(open_ids):
                if client.label(label_id)["status"] != "request":
                    open_ids.discard(label_id)
        except (CrowdPlatformError, requests.RequestException, KeyError, ValueError):
            time.sleep(0.5)
        stop.wait(1.0)


class Campaigns:
    """Robot 0 keeps one small ``rate`` campaign open for the HIT workers."""

    def __init__(self, client, receiver_url: str, workers: int) -> None:
        self.client, self.url, self.workers = client, receiver_url, workers
        self.lock = threading.Lock()
        self.rng = random.Random("soak-campaigns")
        self.current: int | None = None
        self.truth: dict[str, int] = {}
        self.created = 0

    def next_after(self, done: int | None) -> int | None:
        """The open campaign; a new one when ``done`` (the one a worker found empty) is
        still the open one."""
        with self.lock:
            if self.current is None or self.current == done:
                self.current = self._create()
            return self.current

    def _create(self) -> int | None:
        from robots.sim.crowd_http import _grid

        payloads = []
        for k in range(2):
            models = []
            for j in range(3):
                model_id = f"c{self.created}-{k}-{j}"
                self.truth[model_id] = self.rng.randint(1, 5)
                models.append({"id": model_id, "grid": _grid(self.rng)})
            payloads.append({"class_name": "house", "models": models})
        try:
            campaign = self.client.create_campaign(
                kind="rate",
                title=f"Soak {self.created}",
                reward="0.01",
                assignments_per_hit=self.workers,
                assignment_duration_seconds=600,
                lifetime_seconds=60,  # finished by beat when it runs out: campaign.finished
                auto_approval_delay_seconds=5,
                payloads=payloads,
                callback_url=self.url,
                publish=True,
            )
        except Exception:  # an outage: the next worker asks again
            return None
        self.created += 1
        return int(campaign["id"])


def hit_loop(worker, campaigns: Campaigns, stop: threading.Event) -> None:
    import requests

    done: int | None = None
    while not stop.is_set():
        campaign = campaigns.next_after(done)
        if campaign is None:
            stop.wait(1.0)
            continue
        try:
            if worker.signed_up is False:
                worker.signed_up = worker.web.signup(worker.name, secrets.token_urlsafe(16))
                continue
            worker.done = False
            if not worker.work(campaign, campaigns.truth, set()):
                done = campaign
                stop.wait(0.5)
        except requests.RequestException:
            stop.wait(0.5)


# --- the faults ------------------------------------------------------------------------------


def terminate_backends(admin_url: str, database: str) -> int:
    import psycopg

    with psycopg.connect(admin_url, autocommit=True, connect_timeout=3) as conn:
        row = conn.execute(
            "SELECT count(*) FILTER (WHERE pg_terminate_backend(pid)) FROM pg_stat_activity "
            "WHERE datname = %s AND pid <> pg_backend_pid()",
            [database],
        ).fetchone()
    return int(row[0]) if row else 0


def fault_loop(args, stack: dict[str, Proc], admin_url: str, database: str, stop, log) -> None:
    kinds = ["worker killed", "redis restarted", "backends terminated"]
    n = 0
    while not stop.wait(args.fault_every):
        kind = kinds[n % len(kinds)]
        n += 1
        if kind == "worker killed":
            stack["worker"].kill()
            time.sleep(2)
            stack["worker"].start()
        elif kind == "redis restarted":
            stack["redis"].kill()
            time.sleep(3)
            stack["redis"].start()
        else:
            terminated = terminate_backends(admin_url, database)
            kind += f" ({terminated})"
        log.append((time.monotonic(), kind))
        print(f"  fault {n}: {kind}", flush=True)


# --- the end ---------------------------------------------------------------------------------


def outcome(receiver: Receiver) -> dict[str, Any]:
    from django.db import connections
    from django.db.models import Count, F, Q

    from crowdplatform.labels.models import Label
    from crowdplatform.webhooks.models import WebhookDelivery
    from hits.models import HIT, Assignment, Campaign

    GONE = ("returned", "expired")

    connections.close_all()  # the backends were terminated under this process too
    rows = Counter(WebhookDelivery.objects.values_list("event", "status"))
    happened = {
        "label.accepted": Label.objects.filter(accepted_at__isnull=False)
        .exclude(callback_url="")
        .count(),
        "assignment.submitted": Assignment.objects.filter(submitted_at__isnull=False)
        .exclude(hit__campaign__callback_url="")
        .count(),
        "campaign.finished": Campaign.objects.filter(status=Campaign.Status.FINISHED)
        .exclude(callback_url="")
        .count(),
    }
    ids = dict(WebhookDelivery.objects.values_list("delivery_id", "event"))
    with receiver.lock:
        received = Counter(receiver.received)
    by_event: dict[str, dict[str, int]] = {}
    for event in sorted(set(happened) | {e for e, _ in rows}):
        mine = {str(i) for i, e in ids.items() if e == event}
        by_event[event] = {
            "happened": happened.get(event, -1),
            "rows": sum(n for (e, _), n in rows.items() if e == event),
            "delivered": rows.get((event, "delivered"), 0),
            "pending": rows.get((event, "pending"), 0),
            "failed": rows.get((event, "failed"), 0),
            "received": len(mine & set(received)),
            "posts": sum(received[i] for i in mine),
        }
    unknown = set(received) - {str(i) for i in ids}
    miscounted = (
        Label.objects.annotate(recorded=Count("match_set")).exclude(matches=F("recorded")).count()
    )
    over_full = (
        HIT.objects.annotate(taken=Count("assignments", filter=~Q(assignments__status__in=GONE)))
        .filter(taken__gt=F("campaign__assignments_per_hit") + F("extra_assignments"))
        .count()
    )
    return {
        "labels_miscounted": miscounted,
        "hits_over_full": over_full,
        "by_event": by_event,
        "duplicates": sum(n - 1 for n in received.values() if n > 1),
        "ids_twice_or_more": sum(1 for n in received.values() if n > 1),
        "max_posts_of_one_id": max(received.values(), default=0),
        "unknown_ids": len(unknown),
    }


def still_to_come() -> int:
    """Pending deliveries plus open campaigns (beat finishes them when their minute is up,
    which creates their ``campaign.finished`` delivery)."""
    from django.db import connections

    from crowdplatform.webhooks.models import WebhookDelivery
    from hits.models import Campaign

    try:
        return (
            WebhookDelivery.objects.filter(status="pending").count()
            + Campaign.objects.filter(status=Campaign.Status.PUBLISHED).count()
        )
    except Exception:
        connections.close_all()
        return -1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--players", type=int, default=8)
    parser.add_argument("--robots", type=int, default=3)
    parser.add_argument("--workers", type=int, default=4, help="HIT workers")
    parser.add_argument("--fault-every", type=float, default=30.0, help="seconds")
    parser.add_argument("--sweep", type=float, default=15.0, help="WEBHOOK_SWEEP_SECONDS")
    args = parser.parse_args()

    admin_url = os.environ.get("BENCH_POSTGRES_URL", "postgres://postgres@127.0.0.1:5432/postgres")
    try:
        import psycopg

        psycopg.connect(admin_url, autocommit=True, connect_timeout=3).close()
    except Exception as exc:
        print(f"PostgreSQL is not reachable at BENCH_POSTGRES_URL ({exc}); skipping the soak.")
        return 0
    if shutil.which("redis-server") is None:
        print("redis-server is not installed; skipping the soak.")
        return 0

    database = f"bench_soak_{secrets.token_hex(4)}"
    base, _, _ = admin_url.rpartition("/")
    db_url = f"{base}/{database}"
    with psycopg.connect(admin_url, autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{database}"')
    tmp = Path(tempfile.mkdtemp(prefix="soak-"))
    redis_port, http_port = free_port(), free_port()
    receiver = Receiver()
    env = {
        key: value
        for key, value in os.environ.items()
        if not key.startswith(("DJANGO_", "CELERY_", "WEBHOOK_"))
    }
    env.update(
        DJANGO_ENV="production",
        DJANGO_SECRET_KEY=secrets.token_urlsafe(48),
        DJANGO_ALLOWED_HOSTS="127.0.0.1",
        DJANGO_SECURE_SSL_REDIRECT="0",
        DATABASE_URL=db_url,
        REDIS_URL=f"redis://127.0.0.1:{redis_port}/0",
        VAR_DIR=str(tmp),
        MEDIA_ROOT=str(tmp / "media"),
        STATIC_ROOT=str(tmp / "static"),
        SERVE_MEDIA="1",
        WEBHOOK_ALLOW_PRIVATE_HOSTS="1",
        WEBHOOK_SWEEP_SECONDS=str(args.sweep),
        API_THROTTLE_ANON="100000/min",
        API_THROTTLE_USER="100000/min",
        API_THROTTLE_ROBOT="100000/min",
        SIGNUP_LIMIT_PER_HOUR="100000",
        HITS_BEAT_SECONDS="10",
        PYTHONUNBUFFERED="1",
    )
    os.environ.update(env)
    py = sys.executable
    stack: dict[str, Proc] = {
        "redis": Redis(redis_port, tmp / "redis.log"),
        "gunicorn": Proc(
            "gunicorn",
            [py, "-m", "gunicorn", "crowdplatform.wsgi:application", "--workers", "3"]
            + ["--bind", f"127.0.0.1:{http_port}", "--timeout", "30", "--max-requests", "2000"]
            + ["--max-requests-jitter", "200"],
            env,
            tmp / "gunicorn.log",
        ),
        "worker": Proc(
            "worker",
            [py, "-m", "celery", "-A", "crowdplatform", "worker", "--concurrency", "2"]
            + ["--loglevel", "WARNING", "--without-gossip", "--without-mingle"],
            env,
            tmp / "worker.log",
        ),
        "beat": Proc(
            "beat",
            [py, "-m", "celery", "-A", "crowdplatform", "beat", "--loglevel", "WARNING"]
            + ["-s", str(tmp / "beat-schedule")],
            env,
            tmp / "beat.log",
        ),
    }
    stop = threading.Event()
    threads: list[threading.Thread] = []
    faults: list[tuple[float, str]] = []
    try:
        print(
            f"Soak: {args.minutes:g} min, {args.players} players, {args.robots} robots, "
            f"{args.workers} HIT workers, a fault every {args.fault_every:g} s, "
            f"sweep every {args.sweep:g} s",
            flush=True,
        )
        stack["redis"].start()
        tokens, world = prepare(args, receiver.url)
        for name in ("gunicorn", "worker", "beat"):
            stack[name].start()
        base_url = f"http://127.0.0.1:{http_port}"
        import requests

        for _ in range(300):
            try:
                if requests.get(base_url + "/healthz", timeout=5).status_code == 200:
                    break
            except requests.RequestException:
                pass
            time.sleep(0.2)
        count_every_request()
        secure_cookies_over_loopback()

        from robots.client import Client
        from robots.sim.crowd import RingPlan
        from robots.sim.crowd_http import CrowdConfig, HitConfig, HitWorker, Member

        shared = LockedWorld(world)
        config = CrowdConfig(players=args.players, seed=1)
        ring = RingPlan(0.0, 1)
        for i in range(args.players):
            member = Member(
                "honest", i, base_url=base_url, group=GROUP, world=shared, config=config,
                tag="soak", ring=ring,
            )  # fmt: skip
            threads.append(threading.Thread(target=player_loop, args=(member, stop)))
        robots = [Client(base_url, token, timeout=30.0) for token in tokens]
        for k, robot in enumerate(robots):
            threads.append(
                threading.Thread(target=robot_loop, args=(robot, shared, receiver.url, k, stop))
            )
        if args.workers and robots:
            campaigns = Campaigns(robots[0], receiver.url, args.workers)
            hit_config = HitConfig(workers=args.workers, seed=1)
            for i in range(args.workers):
                worker = HitWorker("honest", i, base_url=base_url, config=hit_config, tag="soak")
                threads.append(threading.Thread(target=hit_loop, args=(worker, campaigns, stop)))
        threads.append(
            threading.Thread(
                target=fault_loop, args=(args, stack, admin_url, database, stop, faults)
            )
        )
        started = time.monotonic()
        for t in threads:
            t.daemon = True
            t.start()
        while time.monotonic() - started < args.minutes * 60:
            time.sleep(5)
            with TALLY.lock:
                served = sum(TALLY.status.values())
            print(f"  {time.monotonic() - started:5.0f} s: {served} requests, "
                  f"{sum(receiver.received.values())} webhook POSTs", flush=True)  # fmt: skip
        stop.set()
        for t in threads:
            t.join(timeout=60)
        load_seconds = time.monotonic() - started

        # drain: every delivery created must arrive (a lease and a few sweeps at most)
        drained = time.monotonic()
        limit = 60 + 30 + 4 * args.sweep
        while time.monotonic() - drained < limit and still_to_come() != 0:
            time.sleep(2)
        drain_seconds = time.monotonic() - drained
        result = outcome(receiver)

        print(f"\nLoad: {load_seconds:.0f} s; drained in {drain_seconds:.0f} s")
        print(f"Faults injected: {len(faults)} "
              f"({', '.join(k for _, k in faults) or 'none'})")  # fmt: skip
        with TALLY.lock:
            served = sum(TALLY.status.values())
            status = dict(sorted(TALLY.status.items()))
            errors = TALLY.errors.most_common()
        print(f"Requests served: {served}; by status: {status}")
        failures = sum(n for k, n in errors if k[0] == "5" and not k.startswith("503"))
        failures += sum(n for k, n in errors if not k[0].isdigit())
        print(f"Failures (5xx other than 503, connection errors): {failures}")
        print("Errors by kind:")
        for kind, n in errors:
            print(f"  {n:6d}  {kind}")
        print("Webhooks (happened = what the database says; rows = outbox; received = distinct "
              "ids the receiver got; posts = all POSTs):")  # fmt: skip
        for event, row in result["by_event"].items():
            print(f"  {event:22s} " + ", ".join(f"{k} {v}" for k, v in row.items()))
        expected = sum(r["rows"] for r in result["by_event"].values())
        made = sum(r["received"] for r in result["by_event"].values())
        print(f"Deliveries made {made} of {expected} expected; "
              f"duplicates {result['duplicates']} ({result['ids_twice_or_more']} ids), "
              f"most POSTs of one id {result['max_posts_of_one_id']}, "
              f"unknown ids {result['unknown_ids']}")  # fmt: skip
        print(f"Labels whose match count differs from their matches: "
              f"{result['labels_miscounted']}; HITs with more workers than allowed: "
              f"{result['hits_over_full']}")  # fmt: skip
        return 0
    finally:
        stop.set()
        for name in ("beat", "worker", "gunicorn", "redis"):
            with contextlib.suppress(Exception):  # best effort at the end
                stack[name].stop()
        with contextlib.suppress(Exception):
            from django.db import connections

            connections.close_all()
        with psycopg.connect(admin_url, autocommit=True) as conn:
            conn.execute(f'DROP DATABASE IF EXISTS "{database}" WITH (FORCE)')
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
