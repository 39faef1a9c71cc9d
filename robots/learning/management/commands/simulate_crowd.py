"""``python manage.py simulate_crowd``: a simulated crowd against the real HTTP API.

For each population mix (``--mix``, repeatable; default: the issue's suite) the command
creates a fresh platform attribute group with synthetic ground truth (so that no mix
sees another's labels), lets the crowd of :mod:`robots.sim.crowd` sign up, train and play
real Proof-of-Play games over HTTP (:func:`robots.sim.crowd_http.run_mix`) while a robot
client posts label requests whose truth the simulation drew, and writes a report under
``var/crowd/`` (``crowd-<time>.json`` / ``.png`` and ``latest.json`` / ``.png``): per mix,
wrong and right labels accepted, time to acceptance against the ``eta_seconds`` the API
gave at request time, matches per population, and the issue's targets with ``met``.

Without ``--server`` it serves the project in-process (a threaded ``wsgiref`` server on a
free 127.0.0.1 port, against the current database, after ``load_demo``). With
``--server URL`` the server must use the same database (e.g. ``make serve`` on this
checkout): the groups and the robot's token are made here, everything the crowd and the
robot do goes over HTTP. The players' pace follows ``TILEGAME_ACTION_BURST`` and
``TILEGAME_ACTIONS_PER_SECOND`` of this process's settings (``--burst``/``--rate`` for a
server configured otherwise).

The players recognise unknown tiles by looking at the session's atlas, fetched by the
signed URL the session gives (local media or S3, see ``crowdplatform.media.signing``). They play at ``--pace``
(default 0.9) of the rate the server allows, far faster than people: ``actual / ETA``
shows how the ETA's ``c_m`` compares with that pace (``--calibrate`` lets the platform's own
re-estimation run before each mix's requests). ``--workers`` HIT workers (default 20;
0 skips them) answer a ``rate`` campaign with gold HITs through the worker pages.

The simulated groups (``sim…``) stay in the database afterwards; they are playable
platform groups like any other.
"""

from __future__ import annotations

import io
import logging
import random
import secrets
import sys
import threading
import time
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from socketserver import ThreadingMixIn
from typing import Any
from wsgiref.simple_server import WSGIRequestHandler, WSGIServer, make_server

from django.conf import settings
from django.contrib.auth import get_user_model
from django.core.management import call_command
from django.core.management.base import BaseCommand, CommandError

from crowdplatform.accounts.models import RobotClient
from crowdplatform.accounts.services import robot_client_create, robot_token_issue
from crowdplatform.labels.models import AttributeGroup, RateEstimate
from crowdplatform.labels.selectors import current_cm
from crowdplatform.labels.services import attribute_group_create, ground_truth_create
from crowdplatform.labels.services.rates import rate_estimate_update
from crowdplatform.media.services import image_store
from robots.sim.crowd import WORKERS, Fact, World, parse_mix, picture, picture_png
from robots.sim.crowd_http import CrowdConfig, HitConfig, run_hits, run_mix, write_report

ROBOT_NAME = "crowd-sim"
ATTRIBUTES = ("soft", "medium", "hard")
#: The issue's suite (``--players`` accounts each, plus ``--bots`` scripted bots).
DEFAULT_MIXES = (
    "honest=1",
    "honest=0.8,bot=0.2",
    "honest=0.85,ring=0.15",
    "honest=0.7,sloppy=0.1,random=0.1,same=0.1",
)


# --- set-up shared with the tests ----------------------------------------------------------


def sim_group_create(
    name: str,
    *,
    attributes: Sequence[str] = ATTRIBUTES,
    per_attribute: int = 6,
    seed: int = 0,
    size: int = 96,
) -> tuple[AttributeGroup, World]:
    """A platform group ``name`` with ``per_attribute`` synthetic ground-truth pictures per
    attribute, and the :class:`World` that knows them (honeypots are drawn from these)."""
    group = attribute_group_create(
        owner=None,
        name=name,
        description="Simulated crowd (python manage.py simulate_crowd).",
        attributes=[(a, "") for a in attributes],
    )
    world = World()
    rng = random.Random(f"ground-truth:{name}:{seed}")
    for attribute in attributes:
        for _ in range(per_attribute):
            pic_seed = rng.randrange(2**62)
            image, _ = image_store(upload=picture_png(pic_seed, size), client=None)
            label = ground_truth_create(
                group=group, attribute=attribute, bbox=[0, 0, size, size], image=image
            )
            world.add(picture(pic_seed, size), Fact(f"gt:{label.pk}", attribute, "ground_truth"))
    return group, world


def sim_robot_token() -> str:
    """A fresh token of the ``crowd-sim`` robot client (created, verified, when missing)."""
    client = RobotClient.objects.filter(name=ROBOT_NAME).first()
    if client is None:
        owner = get_user_model().objects.filter(username="requester").first()
        if owner is None:
            owner, _ = get_user_model().objects.get_or_create(username="crowd-sim-owner")
        client, raw = robot_client_create(name=ROBOT_NAME, owner=owner, verified=True)
        return raw
    return robot_token_issue(client=client, label="simulate_crowd")


class _ThreadingServer(ThreadingMixIn, WSGIServer):
    daemon_threads = True
    allow_reuse_address = True


class _QuietHandler(WSGIRequestHandler):
    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 (wsgiref's name)
        pass


def serve_in_process() -> tuple[str, Callable[[], None]]:
    """Serve this project on a free 127.0.0.1 port in a thread; returns (url, stop)."""
    from django.core.wsgi import get_wsgi_application

    httpd = make_server(
        "127.0.0.1",
        0,
        get_wsgi_application(),
        server_class=_ThreadingServer,
        handler_class=_QuietHandler,
    )
    thread = threading.Thread(target=httpd.serve_forever, name="crowd-server", daemon=True)
    thread.start()

    def stop() -> None:
        httpd.shutdown()
        httpd.server_close()

    return f"http://127.0.0.1:{httpd.server_port}", stop


def platform_rule(group: AttributeGroup) -> dict[str, Any]:
    """How the platform accepts a label, as the report states it."""
    cap = settings.LABELS_MAX_MATCHES_PER_PLAYER
    return {
        "aggregation": group.aggregation,
        "min_matches": group.min_matches,
        "accept_confidence": float(group.accept_confidence),
        "max_matches_per_player": cap,
        "probation_honeypots": int(settings.LABELS_PROBATION_HONEYPOTS),
        "probation_reliability": float(settings.LABELS_PROBATION_RELIABILITY),
        "c_m": current_cm(),
        "c_m_source": "live estimate" if RateEstimate.objects.exists() else "paper (0.0241/s)",
    }


def rule_text(rule: dict[str, Any]) -> str:
    cap = rule["max_matches_per_player"]
    capped = "no per-player cap" if not cap else f"cap {cap}"
    if rule["aggregation"] == "share":
        return (
            f"share: >= {rule['min_matches']} matches, share >= "
            f"{rule['accept_confidence']:g}, {capped}"
        )
    return (
        f"weighted: >= {rule['min_matches']} distinct players, posterior >= "
        f"{rule['accept_confidence']:g}, {capped}, probation until "
        f"{rule.get('probation_honeypots', 0)} honeypots at reliability >= "
        f"{rule.get('probation_reliability', 0):g}"
    )


class Command(BaseCommand):
    help = (
        "Run simulated crowds (honest, sloppy, random, always-same, colluding ring, scripted "
        "bots) against the real HTTP API and write a report under var/crowd/."
    )

    def add_arguments(self, parser):
        parser.add_argument("--players", type=int, default=10, help="accounts per mix")
        parser.add_argument(
            "--bots", type=int, default=0, help="scripted-bot accounts added to every mix"
        )
        parser.add_argument(
            "--mix",
            action="append",
            help="population shares, e.g. honest=0.8,bot=0.2 (repeatable; populations: "
            "honest, sloppy, random, same, ring, bot, sybil)",
        )
        parser.add_argument("--requests", type=int, default=10, help="label requests per mix")
        parser.add_argument("--seed", type=int, default=0)
        parser.add_argument("--server", help="base URL of a running server (same database)")
        parser.add_argument("--accuracy", type=float, default=0.9, help="honest players' accuracy")
        parser.add_argument("--ring-tasks", type=float, default=0.2, help="share a ring attacks")
        parser.add_argument(
            "--sybil-accounts", type=int, default=5, help="accounts per sybil (one per session)"
        )
        parser.add_argument(
            "--bot-target", help="the attribute bots claim (default: any wrong one)"
        )
        parser.add_argument(
            "--max-seconds", type=float, default=300.0, help="time limit of each mix's play"
        )
        parser.add_argument("--burst", type=int, help="the server's TILEGAME_ACTION_BURST")
        parser.add_argument("--rate", type=float, help="the server's TILEGAME_ACTIONS_PER_SECOND")
        parser.add_argument(
            "--pace", type=float, default=0.9, help="share of the allowed rate players use"
        )
        parser.add_argument(
            "--workers",
            type=int,
            default=20,
            help="HIT workers answering a rate campaign (0: none)",
        )
        parser.add_argument(
            "--worker-mix",
            default="honest=0.8,sloppy=0.1,random=0.1",
            help="HIT worker shares (honest, sloppy, random)",
        )
        parser.add_argument("--gold", type=int, default=25, help="gold HITs of the rate campaign")
        parser.add_argument("--hits", type=int, default=5, help="plain HITs of the rate campaign")
        parser.add_argument(
            "--calibrate",
            action="store_true",
            help="run the platform's c_m re-estimation (Celery beat's task) before each "
            "mix posts its requests, so ETAs use the live rate of the earlier mixes",
        )
        parser.add_argument("--out", default="", help="report directory (default var/crowd)")
        parser.add_argument(
            "--force", action="store_true", help="allow running with DJANGO_ENV=production"
        )

    def handle(self, *args, **options):
        if settings.PRODUCTION and not options["force"]:
            raise CommandError("Refusing to simulate a crowd in production (use --force).")
        try:
            mixes = [(spec, parse_mix(spec)) for spec in (options["mix"] or DEFAULT_MIXES)]
            worker_mix = parse_mix(options["worker_mix"], WORKERS)
        except ValueError as exc:
            raise CommandError(str(exc)) from exc
        if options["players"] < 0 or options["bots"] < 0 or options["requests"] < 1:
            raise CommandError("--players and --bots must be >= 0, --requests >= 1.")
        logging.getLogger("axes").setLevel(logging.WARNING)  # one line per sign-up otherwise
        call_command("load_demo", stdout=io.StringIO())
        token = sim_robot_token()
        stop: Callable[[], None] | None = None
        url = options["server"]
        if not url:
            url, stop = serve_in_process()
        self.stdout.write(f"Crowd simulation against {url}")
        run_tag = f"sim{datetime.now(UTC):%m%d%H%M}{secrets.token_hex(2)}"
        out_dir = Path(options["out"]) if options["out"] else settings.VAR_DIR / "crowd"
        report: dict[str, Any] = {
            "version": 1,
            "created_at": datetime.now(UTC).isoformat(),
            "server": url,
            "options": {k: v for k, v in options.items() if k not in ("force",)},
            "mixes": [],
        }
        try:
            for k, (spec, shares) in enumerate(mixes):
                group, world = sim_group_create(f"{run_tag}-{k}", seed=options["seed"] + k)
                rule = platform_rule(group)
                report["rule"] = rule_text(rule)
                config = CrowdConfig(
                    players=options["players"],
                    mix=shares,
                    bots=options["bots"],
                    sybil_accounts=options["sybil_accounts"],
                    requests=options["requests"],
                    seed=options["seed"] + k,
                    accuracy=options["accuracy"],
                    ring_tasks=options["ring_tasks"],
                    bot_target=options["bot_target"],
                    max_seconds=options["max_seconds"],
                    burst=options["burst"] or int(settings.TILEGAME_ACTION_BURST),
                    actions_per_second=options["rate"]
                    or float(settings.TILEGAME_ACTIONS_PER_SECOND),
                    pace=options["pace"],
                )
                label = spec + (f" +{options['bots']} bots" if options["bots"] else "")
                calibrate = rate_estimate_update if options["calibrate"] else None
                result = run_mix(
                    base_url=url,
                    robot_token=token,
                    group=group.name,
                    attributes=list(ATTRIBUTES),
                    world=world,
                    config=config,
                    name=f"[{k + 1}/{len(mixes)}] {label}",
                    tag=f"{run_tag}-{k}",
                    progress=self._progress,
                    before_requests=calibrate,
                )
                result["mix"] = label
                result["rule"] = {**rule, **platform_rule(group)}  # c_m as the requests saw it
                report["mixes"].append(result)
                self._end_progress()
                self._print_mix(result)
            if options["workers"] > 0:
                hits = run_hits(
                    base_url=url,
                    robot_token=token,
                    config=HitConfig(
                        workers=options["workers"],
                        mix=worker_mix,
                        hits=options["hits"],
                        gold=options["gold"],
                        accuracy=options["accuracy"],
                        seed=options["seed"],
                        max_seconds=options["max_seconds"],
                    ),
                    tag=f"{run_tag}-hits",
                    progress=self._progress,
                )
                report["hits"] = hits
                self._end_progress()
                self._print_hits(hits)
        finally:
            if stop is not None:
                stop()
        stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
        paths = write_report(report, out_dir, stem=f"crowd-{stamp}")
        paths += write_report(report, out_dir, stem="latest")
        self.stdout.write("Report: " + ", ".join(str(p) for p in paths))

    _last = 0.0

    def _progress(self, text: str) -> None:
        now = time.monotonic()
        if now - self._last < 0.25:
            return
        self._last = now
        stream = self.stderr._out if hasattr(self.stderr, "_out") else sys.stderr
        stream.write("\r" + text[:110].ljust(110))
        stream.flush()

    def _end_progress(self) -> None:
        stream = self.stderr._out if hasattr(self.stderr, "_out") else sys.stderr
        stream.write("\n")
        stream.flush()

    def _print_hits(self, hits: dict[str, Any]) -> None:
        for kind, w in hits["workers"].items():
            self.stdout.write(
                f"HIT workers {kind}: {w['accounts']} accounts, {w['answers']} answers "
                f"({w['gold_answers']} gold), {w['blocked']} blocked"
            )
        for target in hits["targets"]:
            met = "met" if target["met"] else "NOT met"
            self.stdout.write(
                f"    {target['name']}: {target['value']:.3g} (goal {target['goal']}) {met}"
            )

    def _print_mix(self, result: dict[str, Any]) -> None:
        s = result["summary"]
        ratio = s["actual_over_eta"]
        median = "n/a" if ratio["median"] is None else f"{ratio['median']:.2f}"
        p90 = "n/a" if ratio["p90"] is None else f"{ratio['p90']:.2f}"
        self.stdout.write(
            f"{result['mix']}: {s['requests']} requests, {s['accepted_right']} right, "
            f"{s['accepted_wrong']} wrong, {s['open']} open; actual/ETA median {median}, "
            f"p90 {p90}; {result['accounts_created']} accounts, {result['seconds']:.0f} s"
        )
        for target in result["targets"]:
            met = {True: "met", False: "NOT met", None: "n/a"}[target["met"]]
            value = target["value"]
            shown = "n/a" if value is None else f"{value:.3g}"
            self.stdout.write(f"    {target['name']}: {shown} (goal {target['goal']}) {met}")
