"""``python manage.py mturk_publish CAMPAIGN_ID [--sandbox] --base-url https://...``

Creates the campaign's HITs on Mechanical Turk as ExternalQuestions pointing at this
site's ``/hits/external/<hit_id>/`` page (see :mod:`hits.mturk`). AWS credentials come
from the environment (``AWS_ACCESS_KEY_ID``, ``AWS_SECRET_ACCESS_KEY``). The base URL
defaults to ``settings.MTURK_BASE_URL`` or the ``MTURK_BASE_URL`` environment variable.
"""

from __future__ import annotations

import os

from botocore.exceptions import BotoCoreError, ClientError
from django.conf import settings
from django.core.management.base import BaseCommand, CommandError

from hits import mturk
from hits.models import Campaign
from hits.services import CampaignStateError, campaign_publish


class Command(BaseCommand):
    help = "Create a campaign's HITs on Mechanical Turk (ExternalQuestion)."

    def add_arguments(self, parser):
        parser.add_argument("campaign_id", type=int)
        parser.add_argument(
            "--sandbox", action="store_true", help="use the MTurk requester sandbox"
        )
        parser.add_argument(
            "--base-url",
            default=settings.MTURK_BASE_URL or os.environ.get("MTURK_BASE_URL"),
            help="public HTTPS address of this site, e.g. https://crowd.example.org",
        )
        parser.add_argument("--frame-height", type=int, default=0)
        parser.add_argument(
            "--publish", action="store_true", help="publish the campaign here first if needed"
        )

    def handle(self, *args, campaign_id: int, sandbox: bool, base_url, frame_height, publish, **o):
        campaign = Campaign.objects.filter(pk=campaign_id).first()
        if campaign is None:
            raise CommandError(f"no campaign {campaign_id}")
        if not base_url:
            raise CommandError("give --base-url (or set MTURK_BASE_URL)")
        if publish and campaign.status != Campaign.Status.PUBLISHED:
            try:
                campaign_publish(campaign=campaign)
            except CampaignStateError as exc:
                raise CommandError(str(exc)) from None
        client = mturk.mturk_client(sandbox=sandbox)
        try:
            created = mturk.campaign_mturk_publish(
                campaign=campaign, base_url=base_url, client=client, frame_height=frame_height
            )
        except mturk.MTurkPublishError as exc:
            raise CommandError(str(exc)) from None
        except (ClientError, BotoCoreError) as exc:
            done = campaign.hits.exclude(mturk_hit_id="").count()
            raise CommandError(
                f"MTurk refused: {exc} ({done} HIT(s) are on MTurk; run again to continue)"
            ) from None
        where = "sandbox" if sandbox else "production"
        for hit, mturk_id in created:
            self.stdout.write(f"HIT {hit.pk} -> MTurk {mturk_id}")
        skipped = campaign.hits.exclude(mturk_hit_id="").count() - len(created)
        self.stdout.write(
            self.style.SUCCESS(
                f"Created {len(created)} HIT(s) on MTurk {where}"
                + (f"; {skipped} were there already" if skipped else "")
                + f". Workers find them at {mturk.WORKER_SITES[sandbox]}"
            )
        )
