"""The real processes the fault suite starts, stops and kills.

- :class:`RedisServer`: a ``redis-server`` of the test's own on a free port, no persistence,
  so stopping it is an outage of the broker or the cache and nothing else.
- :class:`Receiver`: a webhook receiver in a thread of the test process; it records every
  ``webhook-id`` it is sent, can be slow, and can run a hook on each POST (e.g. terminate
  the worker's database backends while the worker waits for the answer).
- :class:`Service`: a subprocess in its own process group (a Celery worker with its beat,
  or gunicorn), started against the test database, stopped with SIGTERM or killed with
  SIGKILL as a crashed container would be.

The subprocesses read the same environment contract as production (``DATABASE_URL``,
``REDIS_URL``, the declared settings); :func:`database_url` names pytest-django's test
database, which only they and the test's committed data share.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Mapping
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import quote

ROOT = Path(__file__).resolve().parents[2]
REDIS_SERVER = shutil.which("redis-server")
#: Short periods so that the suite proves recovery in seconds (the defaults are minutes).
SWEEP_SECONDS = 2.0
WEBHOOK_TIMEOUT = 2.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def database_url() -> str:
    """``DATABASE_URL`` of the database the tests run on (pytest-django's ``test_<name>``)."""
    from django.db import connection

    s = connection.settings_dict
    user = quote(s.get("USER") or "", safe="")
    password = quote(s.get("PASSWORD") or "", safe="")
    auth = f"{user}:{password}@" if password else (f"{user}@" if user else "")
    host = s.get("HOST") or "127.0.0.1"
    port = s.get("PORT") or "5432"
    return f"postgres://{auth}{host}:{port}/{s['NAME']}"


def backend_pid() -> int:
    """The PostgreSQL backend of this thread's connection (spared by terminate_backends)."""
    from django.db import connection

    with connection.cursor() as cursor:
        cursor.execute("SELECT pg_backend_pid()")
        return int(cursor.fetchone()[0])


def terminate_backends(spare: int) -> int:
    """``pg_terminate_backend`` on every connection to the test database but ``spare``
    (the test's own) and the one it uses: the app's, the worker's. Returns how many."""
    from django.db import connections

    other = connections.create_connection("default")
    try:
        with other.cursor() as cursor:
            cursor.execute(
                "SELECT count(*) FILTER (WHERE pg_terminate_backend(pid)) FROM pg_stat_activity "
                "WHERE datname = current_database() AND pid <> pg_backend_pid() AND pid <> %s",
                [spare],
            )
            return int(cursor.fetchone()[0])
    finally:
        other.close()


def wait_for(predicate: Callable[[], bool], timeout: float, step: float = 0.1) -> float | None:
    """Seconds until ``predicate()`` held, or None after ``timeout``."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if predicate():
            return time.monotonic() - start
        time.sleep(step)
    return None


class RedisServer:
    """A throw-away ``redis-server`` on ``port``: ``start`` again after ``stop`` is the same
    address, empty (as a restarted Redis without persistence is)."""

    def __init__(self, port: int | None = None) -> None:
        self.port = port or free_port()
        self.process: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        return f"redis://127.0.0.1:{self.port}/0"

    def start(self) -> None:
        import redis

        assert REDIS_SERVER is not None
        self.process = subprocess.Popen(
            [REDIS_SERVER, "--port", str(self.port), "--bind", "127.0.0.1"]
            + ["--save", "", "--appendonly", "no"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        client = redis.Redis(port=self.port, socket_connect_timeout=0.5)
        if wait_for(lambda: _pings(client), timeout=10, step=0.05) is None:
            raise RuntimeError(f"redis-server did not start on port {self.port}")

    def stop(self) -> None:
        if self.process is not None:
            self.process.kill()
            self.process.wait(timeout=10)
            self.process = None


def _pings(client) -> bool:
    import redis

    try:
        return bool(client.ping())
    except redis.exceptions.ConnectionError:
        return False


class Receiver:
    """An HTTP webhook receiver on a free loopback port, answering 200 after ``delay``
    seconds (``on_post(delivery_id, n)`` runs first, n = how many times that id came)."""

    def __init__(self, delay: float = 0.0) -> None:
        self.delay = delay
        self.on_post: Callable[[str, int], None] | None = None
        self.received: Counter[str] = Counter()
        self.lock = threading.Lock()
        receiver = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                self.rfile.read(int(self.headers.get("Content-Length") or 0))
                delivery_id = self.headers.get("webhook-id", "")
                with receiver.lock:
                    receiver.received[delivery_id] += 1
                    n = receiver.received[delivery_id]
                if receiver.on_post is not None:
                    receiver.on_post(delivery_id, n)
                time.sleep(receiver.delay)
                self.send_response(200)
                self.send_header("Content-Length", "0")
                self.end_headers()

            def log_message(self, *args: object) -> None:
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server.server_address[1]}/hook"

    def count(self) -> int:
        with self.lock:
            return sum(self.received.values())

    def snapshot(self) -> Counter[str]:
        with self.lock:
            return Counter(self.received)

    def __enter__(self) -> Receiver:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.shutdown()
        self.server.server_close()


class Service:
    """A subprocess in a process group of its own, logging to ``log``."""

    def __init__(self, argv: list[str], env: Mapping[str, str], log: Path, ready: str) -> None:
        self.argv = argv
        self.env = dict(env)
        self.log = log
        self.ready = ready
        self.process: subprocess.Popen[bytes] | None = None

    def start(self, timeout: float = 30.0) -> None:
        offset = self.log.stat().st_size if self.log.exists() else 0
        with self.log.open("ab") as out:
            self.process = subprocess.Popen(
                self.argv,
                cwd=ROOT,
                env=self.env,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        process = self.process

        def ready() -> bool:
            if process.poll() is not None:
                raise RuntimeError(f"{self.argv[2]} exited early:\n{self.tail()}")
            return self.ready in self.log.read_text(errors="replace")[offset:]

        if wait_for(ready, timeout=timeout, step=0.1) is None:
            self.stop()
            raise RuntimeError(f"{self.argv[2]} did not get ready:\n{self.tail()}")

    def kill(self) -> None:
        """SIGKILL to the whole group (the worker, its pool and its beat): no clean-up."""
        if self.process is not None:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait(timeout=10)
            self.process = None

    def stop(self) -> None:
        """At the end of a test: SIGKILL too (a warm shutdown waits for beat; the broker
        and the data are thrown away anyway)."""
        try:
            self.kill()
        except ProcessLookupError:
            self.process = None

    def tail(self, lines: int = 40) -> str:
        if not self.log.exists():
            return ""
        return "\n".join(self.log.read_text(errors="replace").splitlines()[-lines:])


def base_env(*, redis_url: str, var_dir: Path, **extra: str) -> dict[str, str]:
    env = {
        key: value
        for key, value in os.environ.items()
        if not key.startswith(("DJANGO_", "CELERY_", "WEBHOOK_", "PYTEST"))
    }
    env.update(
        DATABASE_URL=database_url(),
        REDIS_URL=redis_url,
        VAR_DIR=str(var_dir),
        MEDIA_ROOT=str(var_dir / "media"),
        PYTHONUNBUFFERED="1",
        **extra,
    )
    return env


def celery_worker(env: Mapping[str, str], log: Path, schedule: Path) -> Service:
    """``celery -A crowdplatform worker -B``: two prefork processes and the beat (the
    sweeper) in one process group."""
    argv = [sys.executable, "-m", "celery", "-A", "crowdplatform", "worker", "-B"]
    argv += ["-s", str(schedule), "--pool=prefork", "--concurrency=2", "--loglevel=INFO"]
    argv += ["--without-gossip", "--without-mingle", "--without-heartbeat"]
    return Service(argv, env, log, ready=" ready.")


def gunicorn(env: Mapping[str, str], log: Path, port: int, workers: int = 2) -> Service:
    argv = [sys.executable, "-m", "gunicorn", "crowdplatform.wsgi:application"]
    argv += ["--bind", f"127.0.0.1:{port}", "--workers", str(workers), "--timeout", "30"]
    argv += ["--preload"]  # Django imported once, before the fork: ready sooner
    return Service(argv, env, log, ready="Booting worker")
