"""``python manage.py reproduce NAME [--seed S] [--quick] [--crowd C] [--platform] [--out DIR]``:
a seed paper's figure or table beside ours (see :mod:`robots.reproduce` and
docs/reproduction.md). ``--platform`` (seed000-fig8) has the simulated participants answer
through ``compare`` HITs stored in the database (:mod:`robots.learning.study`)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from django.core.management.base import BaseCommand, CommandError

from robots.reproduce import CROWDS, DEFAULT_OUT, EXPERIMENTS, ON_PLATFORM, run
from robots.reproduce.base import format_table


class Command(BaseCommand):
    help = "Reproduce a figure or table of the seed papers: " + ", ".join(EXPERIMENTS)

    def add_arguments(self, parser):
        parser.add_argument("name", help=f"one of: {', '.join(EXPERIMENTS)}, or all")
        parser.add_argument("--seed", type=int, default=0)
        parser.add_argument("--quick", action="store_true", help="small sizes, seconds")
        parser.add_argument("--out", default=None, help=f"output directory ({DEFAULT_OUT})")
        parser.add_argument(
            "--crowd", default="calibrated", choices=CROWDS, help="simulated people"
        )
        parser.add_argument(
            "--platform",
            action="store_true",
            help=f"{', '.join(ON_PLATFORM)}: answer through HITs stored in the database",
        )

    def handle(self, *args, name, seed, quick, out, crowd, platform, **options):
        if name not in EXPERIMENTS and name != "all":
            raise CommandError(
                f"unknown experiment {name!r}; choose one of: {', '.join(EXPERIMENTS)}, all"
            )
        names = list(EXPERIMENTS) if name == "all" else [name]
        if platform and any(n not in ON_PLATFORM for n in names):
            raise CommandError(f"--platform works for {', '.join(ON_PLATFORM)} only")
        collect = None
        if platform:
            from robots.learning.study import collect_on_platform

            collect = collect_on_platform
        for experiment in names:
            start = time.perf_counter()
            outcome = run(
                experiment,
                seed=seed,
                quick=quick,
                out_dir=Path(out) if out else DEFAULT_OUT,
                crowd=crowd,
                collect=collect,
                progress=lambda message: print(f"... {message}", file=sys.stderr, flush=True),
            )
            self.stdout.write(format_table(outcome))
            for line in outcome.assumptions:
                self.stdout.write(f"  assumed: {line}")
            elapsed = time.perf_counter() - start
            self.stdout.write(f"  wrote: {', '.join(outcome.files)} ({elapsed:.1f} s)\n")
