from django.contrib.auth import get_user_model
from django.core.management.base import BaseCommand, CommandError

from crowdplatform.accounts.models import RobotClient
from crowdplatform.accounts.services import robot_client_create


class Command(BaseCommand):
    help = "Create a robot client and print its API token on the last line."

    def add_arguments(self, parser):
        parser.add_argument("name")
        parser.add_argument(
            "--owner", help="username of the owning user (default: a new user robot-NAME)"
        )
        parser.add_argument("--verified", action="store_true")

    def handle(self, *args, name: str, owner: str | None, verified: bool, **options):
        if RobotClient.objects.filter(name=name).exists():
            raise CommandError(f"A robot client named {name!r} already exists.")
        user_model = get_user_model()
        if owner:
            try:
                owner_user = user_model.objects.get(username=owner)
            except user_model.DoesNotExist as exc:
                raise CommandError(f"No user named {owner!r}.") from exc
        else:
            owner_user, created = user_model.objects.get_or_create(username=f"robot-{name}")
            if created:
                owner_user.set_unusable_password()
                owner_user.save(update_fields=["password"])
        client, raw = robot_client_create(name=name, owner=owner_user, verified=verified)
        self.stdout.write(f"Robot client {client.name} (id {client.pk}) owned by {owner_user}.")
        self.stdout.write("Token (shown once; send it as 'Authorization: Token <token>'):")
        self.stdout.write(raw)
