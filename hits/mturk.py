"""Publishing a campaign's HITs on Amazon Mechanical Turk as ExternalQuestions (boto3).

Each local HIT becomes one MTurk HIT whose question is an ExternalQuestion pointing at
``<base_url>/hits/external/<hit_id>/`` (see :mod:`hits.views_external`); MTurk appends
``assignmentId``, ``hitId``, ``workerId`` and ``turkSubmitTo``. The MTurk HIT id is stored
on the HIT, so publishing again skips HITs already on MTurk, and every ``create_hit``
carries ``UniqueRequestToken=crowdplatform-hit-<id>`` so a retried call cannot create a
duplicate on MTurk's side either.

Credentials come from boto3's usual chain (``AWS_ACCESS_KEY_ID`` /
``AWS_SECRET_ACCESS_KEY`` in the environment, or a profile); nothing is stored here.
"""

from __future__ import annotations

from datetime import timedelta
from typing import Any
from xml.sax.saxutils import escape

from django.urls import reverse
from django.utils import timezone

from crowdplatform.core.errors import Conflict

from .models import HIT, Campaign

REGION = "us-east-1"  # MTurk's only region
ENDPOINTS = {
    True: "https://mturk-requester-sandbox.us-east-1.amazonaws.com",
    False: "https://mturk-requester.us-east-1.amazonaws.com",
}
WORKER_SITES = {True: "https://workersandbox.mturk.com", False: "https://worker.mturk.com"}
EXTERNAL_QUESTION_NS = (
    "http://mechanicalturk.amazonaws.com/AWSMechanicalTurkDataSchemas/2006-07-14/"
    "ExternalQuestion.xsd"
)
MIN_LIFETIME = 60
MAX_LIFETIME = 365 * 86400
MAX_AUTO_APPROVAL = 30 * 86400


class MTurkPublishError(Conflict, ValueError):
    """The campaign cannot be published on MTurk as it is."""


def mturk_client(*, sandbox: bool) -> Any:
    """A boto3 MTurk client for the sandbox or production requester endpoint."""
    import boto3

    return boto3.client("mturk", region_name=REGION, endpoint_url=ENDPOINTS[sandbox])


def external_url(*, base_url: str, hit: HIT) -> str:
    return base_url.rstrip("/") + reverse("hits:external", args=[hit.pk])


def external_question_xml(url: str, *, frame_height: int = 0) -> str:
    """The ExternalQuestion document (frame height 0 = MTurk sizes the frame)."""
    return (
        f'<ExternalQuestion xmlns="{EXTERNAL_QUESTION_NS}">'
        f"<ExternalURL>{escape(url)}</ExternalURL>"
        f"<FrameHeight>{int(frame_height)}</FrameHeight>"
        "</ExternalQuestion>"
    )


def _seconds(value: timedelta, lo: int, hi: int) -> int:
    return max(lo, min(hi, int(value.total_seconds())))


def create_hit_params(
    *, campaign: Campaign, hit: HIT, base_url: str, frame_height: int = 0, now=None
) -> dict[str, Any]:
    """The ``create_hit`` arguments for one HIT (lifetime = what is left of the campaign's)."""
    now = now or timezone.now()
    remaining = campaign.expires_at - now if campaign.expires_at else campaign.lifetime
    return {
        "MaxAssignments": campaign.assignments_per_hit,
        "AutoApprovalDelayInSeconds": _seconds(campaign.auto_approval_delay, 0, MAX_AUTO_APPROVAL),
        "LifetimeInSeconds": _seconds(remaining, MIN_LIFETIME, MAX_LIFETIME),
        "AssignmentDurationInSeconds": _seconds(campaign.assignment_duration, 30, MAX_LIFETIME),
        "Reward": f"{campaign.reward:.2f}",
        "Title": campaign.title[:128],
        "Keywords": f"crowdplatform, {campaign.kind}",
        "Description": (campaign.description or campaign.title)[:2000],
        "Question": external_question_xml(
            external_url(base_url=base_url, hit=hit), frame_height=frame_height
        ),
        "RequesterAnnotation": f"crowdplatform campaign {campaign.pk} hit {hit.pk}",
        "UniqueRequestToken": f"crowdplatform-hit-{hit.pk}",
    }


def campaign_mturk_publish(
    *, campaign: Campaign, base_url: str, client: Any, frame_height: int = 0
) -> list[tuple[HIT, str]]:
    """Create the campaign's HITs on MTurk (those not there yet); returns (hit, MTurk id).

    The local campaign must be published (the external page accepts work only then), and
    the base URL must be HTTPS (MTurk refuses other ExternalURLs). A failing call raises
    after the HITs created so far were stored, so running again continues where it stopped.
    """
    if not base_url.startswith("https://"):
        raise MTurkPublishError("the base URL must start with https:// (MTurk requires it)")
    campaign.refresh_from_db()
    if campaign.status != Campaign.Status.PUBLISHED:
        raise MTurkPublishError(f"campaign {campaign.pk} is {campaign.status}: publish it first")
    created = []
    for hit in campaign.hits.filter(mturk_hit_id="").order_by("id"):
        response = client.create_hit(
            **create_hit_params(
                campaign=campaign, hit=hit, base_url=base_url, frame_height=frame_height
            )
        )
        mturk_id = response["HIT"]["HITId"]
        HIT.objects.filter(pk=hit.pk, mturk_hit_id="").update(mturk_hit_id=mturk_id)
        created.append((hit, mturk_id))
    return created
