"""``python manage.py run_scenario NAME``: one robot scenario end to end, over HTTP.

The scenarios are the modules of :mod:`robots.scenarios` (``registry()``): each one
drives its MuJoCo robot and its simulated people against the platform's real HTTP API
only. This command prepares the platform for it and runs it:

1. ``load_demo`` (idempotent): the demo accounts and groups;
2. the scenario's robot client ``scenario-<name>`` (verified, owned by the demo
   requester; created once) with a fresh token; a signed-in person acting for the robot
   (``scenario-user``, password :data:`USER_PASSWORD`) for scenarios with a user page;
   ``--players`` accounts ``scenario-player-<i>`` the simulated players log in to;
3. the platform attribute groups the module declares in ``platform_groups(seed)`` (if
   it has one), with their ground truth, created once;
4. unless ``--base-url`` is given, an in-process threaded HTTP server on a free
   127.0.0.1 port serving this database; Celery tasks then run eagerly in this process
   (the trigger's ``jobs.create`` included), whatever ``REDIS_URL`` says. Of the beat
   tasks one matters here and runs every :data:`BEAT_SECONDS` in a thread:
   ``jobs.dispatch_fired``, which creates the job of an acceptance whose eager
   ``jobs.create`` failed (SQLite answers "database is locked" under the players'
   concurrent writes). The others (lease requeue, webhook sweep, c_m estimate, campaign
   expiry) do not run: the scenarios finish well inside every lease and need none;
5. runs ``module.run(ctx)`` with a line of progress, and writes its report as
   ``var/scenarios/<name>/report.json`` next to the PNG plots and frames it wrote.

With ``make serve`` running on this checkout, ``--base-url http://127.0.0.1:8000`` lets a
person take part in the browser (``/play/``, the scenario's group); that server's own
Celery settings then apply (eager without ``REDIS_URL``; with Redis a worker must run).
"""

from __future__ import annotations

import io
import json
import logging
import sys
import threading
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import requests
from django.conf import settings
from django.contrib.auth import get_user_model
from django.core.management import call_command
from django.core.management.base import BaseCommand, CommandError
from django.db import connections, transaction

from crowdplatform.accounts.models import RobotClient, WorkerProfile
from crowdplatform.accounts.services import robot_client_create, robot_token_issue
from crowdplatform.celery import app as celery_app
from crowdplatform.labels.models import AttributeGroup, Label
from crowdplatform.labels.services import attribute_group_create, ground_truth_create
from crowdplatform.media.services import image_store
from robots.learning.management.commands.simulate_crowd import serve_in_process
from robots.scenarios.base import ScenarioContext, registry

BEAT_SECONDS = 2.0
USER_NAME = "scenario-user"
#: Demo-only password of the person acting for a scenario's robot (like load_demo's).
USER_PASSWORD = "scenario-user-2026"  # noqa: S105
#: Demo-only password of the simulated players' accounts ``scenario-player-<i>``.
PLAYER_PASSWORD = "scenario-player-2026"  # noqa: S105


def scenario_robot(name: str) -> tuple[RobotClient, str]:
    """The scenario's robot client (created once, verified) and a fresh token of it."""
    client = RobotClient.objects.filter(name=f"scenario-{name}").first()
    if client is None:
        owner = get_user_model().objects.filter(username="requester").first()
        if owner is None:
            owner, _ = get_user_model().objects.get_or_create(username="scenario-owner")
        client, raw = robot_client_create(name=f"scenario-{name}", owner=owner, verified=True)
        return client, raw
    return client, robot_token_issue(client=client, label="run_scenario")


def scenario_user() -> dict[str, str]:
    """The signed-in person acting for the robot (known password, demo only)."""
    user, created = get_user_model().objects.get_or_create(username=USER_NAME)
    if created or not user.check_password(USER_PASSWORD):
        user.set_password(USER_PASSWORD)
        user.save(update_fields=["password"])
    WorkerProfile.objects.get_or_create(user=user, defaults={"display_name": "Scenario user"})
    return {"username": USER_NAME, "password": USER_PASSWORD}


def scenario_players(n: int) -> list[dict[str, str]]:
    """``n`` player accounts the simulated players log in to (made once: the platform
    allows only ``SIGNUP_LIMIT_PER_HOUR`` sign-ups per address, and a returning player
    keeps the level it reached, so later runs skip the training levels)."""
    logins = []
    for i in range(n):
        name = f"scenario-player-{i}"
        user, created = get_user_model().objects.get_or_create(username=name)
        if created:
            user.set_password(PLAYER_PASSWORD)
            user.save(update_fields=["password"])
            WorkerProfile.objects.get_or_create(user=user, defaults={"display_name": name})
        logins.append({"username": name, "password": PLAYER_PASSWORD})
    return logins


@transaction.atomic
def platform_group_ensure(name: str, spec: dict[str, Any]) -> AttributeGroup:
    """A platform group with its ground truth ``[(attribute, png, bbox), ...]``, once."""
    group = AttributeGroup.objects.filter(name=name, owner__isnull=True).first()
    if group is None:
        group = attribute_group_create(
            owner=None,
            name=name,
            description=spec.get("description", ""),
            attributes=[(a, "") for a in spec["attributes"]],
        )
    for attribute, png, bbox in spec.get("ground_truth", []):
        image, _ = image_store(upload=io.BytesIO(png), client=None)
        if Label.objects.filter(
            group=group, image=image, status=Label.Status.GROUND_TRUTH
        ).exists():
            continue
        ground_truth_create(group=group, attribute=attribute, bbox=list(bbox), image=image)
    return group


def prepare(
    name: str, module: Any, *, seed: int = 0, players: int = 0
) -> tuple[str, dict[str, Any]]:
    """Demo data, the robot, the user, the players' accounts and the scenario's groups;
    returns (token, accounts)."""
    call_command("load_demo", stdout=io.StringIO())
    _, token = scenario_robot(name)
    groups: dict[str, int] = {}
    declare = getattr(module, "platform_groups", None)
    if callable(declare):
        for group_name, spec in declare(seed).items():
            groups[group_name] = platform_group_ensure(group_name, spec).pk
    accounts = {
        "user": scenario_user(),
        "requester": {"username": "requester", "password": "requester-demo-2026"},
        "players": scenario_players(players),
        "attribute_groups": groups,
        "game": {
            "burst": int(settings.TILEGAME_ACTION_BURST),
            "actions_per_second": float(settings.TILEGAME_ACTIONS_PER_SECOND),
        },
    }
    return token, accounts


def reachable(base_url: str) -> None:
    """Raise CommandError unless ``base_url`` answers ``/healthz``."""
    try:
        response = requests.get(f"{base_url}/healthz", timeout=5)
    except requests.RequestException as exc:
        raise CommandError(
            f"Cannot reach the platform at {base_url} ({type(exc).__name__}). "
            "Start it (make serve) or leave out --base-url to serve it in-process."
        ) from None
    if response.status_code >= 500:
        raise CommandError(
            f"The platform at {base_url} answered /healthz with {response.status_code}."
        )


def start_beat(period: float = BEAT_SECONDS) -> threading.Event:
    """Run ``jobs.dispatch_fired`` every ``period`` seconds in a thread until the event is
    set (the in-process stand-in for Celery beat)."""
    stop = threading.Event()

    def beat() -> None:
        try:
            while not stop.wait(period):
                try:
                    celery_app.signature("jobs.dispatch_fired").apply()
                except Exception:  # noqa: BLE001 (the next beat tries again)
                    logging.getLogger(__name__).warning("jobs.dispatch_fired failed", exc_info=True)
        finally:
            connections.close_all()

    threading.Thread(target=beat, name="scenario-beat", daemon=True).start()
    return stop


class Command(BaseCommand):
    help = (
        "Run one robot scenario end to end against the platform over HTTP and write "
        "var/scenarios/<name>/report.json with its plots and frames."
    )

    def add_arguments(self, parser):
        try:
            names = ", ".join(registry())
        except Exception:  # noqa: BLE001 (help text only; handle() reports the error)
            names = "see robots/scenarios/"
        parser.add_argument("name", help=f"the scenario: {names}")
        parser.add_argument("--players", type=int, default=None, help="simulated game players")
        parser.add_argument("--workers", type=int, default=None, help="simulated HIT workers")
        parser.add_argument("--seed", type=int, default=0)
        parser.add_argument("--quick", action="store_true", help="small sizes (a first try)")
        parser.add_argument(
            "--base-url",
            default="",
            help="a running server on this database (e.g. http://127.0.0.1:8000 with make "
            "serve); default: serve in-process",
        )
        parser.add_argument("--out", default="", help="report folder (default var/scenarios/NAME)")
        parser.add_argument("--force", action="store_true", help="run even in production")

    def handle(self, *args, **options):
        scenarios = registry()
        name = options["name"]
        if name not in scenarios:
            raise CommandError(
                f"Unknown scenario {name!r}: choose one of {', '.join(scenarios) or '(none)'}."
            )
        if settings.PRODUCTION and not options["force"]:
            raise CommandError("Refusing to run a scenario in production (use --force).")
        for flag in ("players", "workers"):
            if options[flag] is not None and options[flag] < 0:
                raise CommandError(f"--{flag} must be >= 0.")
        base_url = options["base_url"].rstrip("/")
        if base_url:
            reachable(base_url)
        module = scenarios[name]
        logging.getLogger("axes").setLevel(logging.WARNING)
        logging.getLogger("celery.app.trace").setLevel(logging.WARNING)  # a line per task
        defaults = ScenarioContext(base_url="", robot_token="", out_dir=Path("."))
        players = defaults.players if options["players"] is None else options["players"]
        workers = defaults.workers if options["workers"] is None else options["workers"]
        token, accounts = prepare(name, module, seed=options["seed"], players=players)
        out_dir = Path(options["out"]) if options["out"] else settings.VAR_DIR / "scenarios" / name
        out_dir.mkdir(parents=True, exist_ok=True)
        stop = None
        beat: threading.Event | None = None
        eager = celery_app.conf.task_always_eager
        if not base_url:
            celery_app.conf.task_always_eager = True  # jobs.create runs here, after commit
            base_url, stop = serve_in_process()
            beat = start_beat()
        ctx = ScenarioContext(
            base_url=base_url,
            robot_token=token,
            out_dir=out_dir,
            seed=options["seed"],
            players=players,
            workers=workers,
            quick=options["quick"],
            progress=self._progress,
            accounts=accounts,
        )
        self.stdout.write(f"Scenario {name} against {base_url} (report in {out_dir})")
        started = time.monotonic()
        try:
            report = module.run(ctx)
        finally:
            self._end_progress()
            if beat is not None:
                beat.set()
            if stop is not None:
                stop()
            celery_app.conf.task_always_eager = eager
        document = {
            "scenario": name,
            "created_at": datetime.now(UTC).isoformat(),
            "base_url": base_url,
            "options": {
                "players": ctx.players,
                "workers": ctx.workers,
                "seed": ctx.seed,
                "quick": ctx.quick,
            },
            "seconds": round(time.monotonic() - started, 2),
            "report": report,
        }
        path = out_dir / "report.json"
        path.write_text(json.dumps(document, indent=2, default=str) + "\n")
        written = sorted(p.name for p in out_dir.glob("*.png"))
        self.stdout.write(f"Report: {path} ({document['seconds']} s)")
        if written:
            self.stdout.write("Images: " + ", ".join(written))

    _last = 0.0

    def _progress(self, message: str, fraction: float | None = None) -> None:
        now = time.monotonic()
        if now - self._last < 0.2 and fraction is None:
            return
        self._last = now
        text = f"[{fraction:4.0%}] {message}" if fraction is not None else f"       {message}"
        stream = getattr(self.stderr, "_out", sys.stderr)
        stream.write("\r" + text[:110].ljust(110))
        stream.flush()

    def _end_progress(self) -> None:
        stream = getattr(self.stderr, "_out", sys.stderr)
        stream.write("\n")
        stream.flush()
