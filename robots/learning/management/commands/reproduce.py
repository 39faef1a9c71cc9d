"""``python manage.py reproduce NAME [--seed S] [--quick] [--out DIR]``: a seed paper's
figure or table beside ours (see :mod:`robots.reproduce` and docs/reproduction.md)."""

from __future__ import annotations

from django.core.management.base import BaseCommand, CommandError

from robots.reproduce import EXPERIMENTS
from robots.reproduce.__main__ import main


class Command(BaseCommand):
    help = "Reproduce a figure or table of the seed papers: " + ", ".join(EXPERIMENTS)

    def add_arguments(self, parser):
        parser.add_argument("name", help=f"one of: {', '.join(EXPERIMENTS)}, or all")
        parser.add_argument("--seed", type=int, default=0)
        parser.add_argument("--quick", action="store_true", help="small sizes, seconds")
        parser.add_argument("--out", default=None, help="output directory (var/reproduce)")
        parser.add_argument(
            "--crowd",
            default="calibrated",
            choices=("calibrated", "harsh"),
            help="simulated people",
        )

    def handle(self, *args, name, seed, quick, out, crowd, **options):
        if name not in EXPERIMENTS and name != "all":
            raise CommandError(
                f"unknown experiment {name!r}; choose one of: {', '.join(EXPERIMENTS)}, all"
            )
        argv = [name, "--seed", str(seed), "--crowd", crowd] + (["--quick"] if quick else [])
        if out:
            argv += ["--out", out]
        main(argv, prog="manage.py reproduce")
