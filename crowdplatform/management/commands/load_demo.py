"""Load the demo data (idempotent): accounts, a robot client, and every app's demo content.

Each installed app may ship ``<app>/demo.py`` with ``load(ctx: DemoContext) -> None``;
they run in INSTALLED_APPS order after the accounts exist. Running the command twice
changes nothing the second time.
"""

from __future__ import annotations

import importlib
import importlib.util

from django.apps import apps
from django.conf import settings
from django.core.management.base import BaseCommand, CommandError

from crowdplatform.demo import DemoContext, demo_accounts_ensure


class Command(BaseCommand):
    help = "Create (or refresh) the demo accounts and demo content; prints logins and the token."

    def add_arguments(self, parser):
        parser.add_argument(
            "--force", action="store_true", help="allow running with DJANGO_ENV=production"
        )

    def handle(self, *args, force: bool, **options):
        if settings.PRODUCTION and not force:
            raise CommandError("Refusing to load demo accounts in production (use --force).")
        ctx = demo_accounts_ensure(stdout=self.stdout)
        for config in apps.get_app_configs():
            module_name = f"{config.name}.demo"
            if config.name == "crowdplatform" or importlib.util.find_spec(module_name) is None:
                continue
            module = importlib.import_module(module_name)
            loader = getattr(module, "load", None)
            if callable(loader):
                loader(ctx)
        self._summary(ctx)

    def _summary(self, ctx: DemoContext) -> None:
        port = ctx.port
        w = self.stdout.write
        w("")
        w(self.style.SUCCESS("Demo data ready."))
        w(f"  Site:        http://127.0.0.1:{port}/")
        w(f"  Admin:       http://127.0.0.1:{port}/admin/   (requester / {ctx.requester_password})")
        w(
            f"  Worker:      http://127.0.0.1:{port}/accounts/login/   (worker / {ctx.worker_password})"
        )
        w(f"  API docs:    http://127.0.0.1:{port}/api/docs/")
        w(f"  Robot token: {ctx.robot_token}")
        w(
            f"  Try:         curl -H 'Authorization: Token {ctx.robot_token}' "
            f"http://127.0.0.1:{port}/api/v1/me/"
        )
