"""Keep the requesters group's permissions current after every migrate."""

from django.db.models.signals import post_migrate
from django.dispatch import receiver


@receiver(post_migrate)
def refresh_requesters_group(sender, **kwargs) -> None:
    # Runs once per migrated app; only the last refresh matters, and it is cheap.
    from crowdplatform.accounts.services import requester_group_ensure

    requester_group_ensure()
