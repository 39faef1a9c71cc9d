"""Print the table of docs/settings.md from the declarations in settings.py."""

from django.conf import settings
from django.core.management.base import BaseCommand

from crowdplatform.core.declare import markdown_table


class Command(BaseCommand):
    help = "Print the table of every declared application setting (for docs/settings.md)."

    def handle(self, *args, **options):
        self.stdout.write(markdown_table(settings.APP_SETTINGS), ending="")
