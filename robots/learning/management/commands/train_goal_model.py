"""Train a new goal model version now (or enqueue it) and print its metrics."""

from __future__ import annotations

from django.core.management.base import BaseCommand, CommandError

from crowdplatform.core.grid import COLOURS
from robots.learning import selectors, services
from robots.learning.models import GoalModelVersion


def _pct(value) -> str:
    return "  —  " if value is None else f"{100 * value:5.1f}%"


class Command(BaseCommand):
    help = (
        "Train a goal model from approved build answers (all build campaigns, or --campaign "
        "ids), or from synthetic demonstrations (--synthetic), and store it as a new version."
    )

    def add_arguments(self, parser):
        parser.add_argument(
            "--campaign", type=int, action="append", dest="campaigns", help="repeatable"
        )
        parser.add_argument(
            "--synthetic",
            action="store_true",
            help="train on robots.imitation.synthetic demonstrations (not crowd data)",
        )
        parser.add_argument(
            "--specified",
            choices=GoalModelVersion.Specified.values,
            default=GoalModelVersion.Specified.FULL,
            help="which build answers: full (fully specified, the default), partial or any",
        )
        parser.add_argument("--n-per-class", type=int, default=None)
        parser.add_argument("--seed", type=int, default=None)
        parser.add_argument(
            "--enqueue", action="store_true", help="queue a Celery task instead of training here"
        )

    def handle(self, *args, campaigns, synthetic, specified, n_per_class, seed, enqueue, **options):
        if synthetic and campaigns:
            raise CommandError("--synthetic and --campaign exclude each other")
        if campaigns and (unknown := selectors.unknown_build_campaigns(campaigns)):
            raise CommandError(f"not build campaigns: {', '.join(map(str, unknown))}")
        kwargs: dict = {"campaign_ids": campaigns, "specified": specified}
        if synthetic:
            args = {}
            if n_per_class is not None:
                if n_per_class < 1:
                    raise CommandError("--n-per-class must be at least 1")
                args["n_per_class"] = n_per_class
            if seed is not None:
                args["random_state"] = seed
            kwargs = {"source": GoalModelVersion.Source.SYNTHETIC, "synthetic": args}
        if enqueue:
            version = services.goal_model_training_request(**kwargs)
            self.stdout.write(f"Goal model v{version.version} queued ({version.status}).")
            return
        try:
            version = services.goal_model_train(**kwargs)
        except services.TrainingDataError as exc:
            raise CommandError(str(exc)) from exc
        self._report(version)

    def _report(self, version: GoalModelVersion) -> None:
        w = self.stdout.write
        metrics = version.metrics or {}
        w(
            self.style.SUCCESS(
                f"Goal model v{version.version} ready: {version.training_size} "
                f"{version.source} demonstrations of {len(metrics.get('class_counts', {}))} "
                "classes; it is now serving."
            )
        )
        held = metrics.get("held_out")
        if not held:
            w(f"  {metrics.get('note', 'no held-out metrics')}")
            return
        w(f"  held-out accuracy (train {held['train']} / test {held['test']}):")
        w(f"    class     {_pct(held['class'])}")
        for colour in COLOURS:
            w(
                f"    {colour:<9} {_pct(held['parts'][colour])}   "
                f"missing {_pct(held['missing'][colour])}"
            )
        w(f"    all four  {_pct(held['all_four'])}")
