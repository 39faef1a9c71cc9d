"""The outline kind's image pool (seed 002 §III-C) and its COCO export.

An image is outlined in rounds. A round is one HIT showing the image and the outlines
collected so far; its workers each outline at least one further object or tick *all
done*. When every HIT of the image in the campaign is complete -- no assignment accepted
or submitted any more, and as many reviewed answers as the campaign asks per HIT -- the
campaign's rule decides (:func:`crowdplatform.quality.geometry.image_done` over the
image's approved answers, oldest first):

* all done: the image leaves the pool (no new HIT);
* otherwise a new HIT for the same image is posted, its ``outlines_so_far`` the first
  HIT's plus every consensus object found since (:func:`hits.kinds.outline.next_outlines_so_far`),
  until the image has had ``max_rounds`` HITs.

:func:`outline_image_advance` does this; it is called after an assignment is approved or
rejected (``hits.services.assignments``) and does nothing for other kinds or gold HITs.
It locks the image's HITs (``SELECT ... FOR UPDATE``, ascending id) so two reviews that
complete the round at the same time post one HIT, not two; calling it again changes
nothing (the new HIT has open slots, so the image is waiting).

Choices: "one" worker's all done (the seed's rule) does not close the open slots of the
current HIT -- they finish, and the rule is applied once the round is complete. A round
whose answers were all rejected is posted again with the same outlines.
"""

from __future__ import annotations

import os
from collections import defaultdict
from dataclasses import dataclass
from typing import Any, Literal

from django.core.exceptions import ObjectDoesNotExist
from django.db import transaction
from django.db.models import Count, Prefetch

from crowdplatform.media.models import Image
from crowdplatform.quality.coco import CocoBuilder
from crowdplatform.quality.geometry import image_done
from hits.kinds.outline import UNNAMED, clean_config, image_objects, next_outlines_so_far
from hits.models import HIT, Assignment, Campaign

from .campaigns import CampaignStateError, HitItem, hits_add

S = Assignment.Status
KIND = "outline"

Status = Literal["skipped", "waiting", "done", "reposted", "max_rounds", "closed"]


@dataclass(frozen=True)
class OutlineStep:
    """What :func:`outline_image_advance` did.

    ``status``: ``"skipped"`` (not an outline HIT, or a gold one), ``"waiting"`` (a HIT of
    the image still has open slots or unreviewed work), ``"done"`` (all done: the image
    left the pool), ``"reposted"`` (``hit`` is the new HIT), ``"max_rounds"`` (not done,
    but the image had all its rounds), ``"closed"`` (the campaign is finished).
    """

    status: Status
    image_id: int | None = None
    rounds: int = 0
    hit: HIT | None = None


def image_hits(*, campaign: Campaign, image_id: int):
    """The campaign's (non-gold) HITs of one image, oldest first."""
    return HIT.objects.filter(
        campaign=campaign, is_gold=False, payload__image_id=image_id
    ).order_by("id")


def hit_complete(*, hit: HIT, campaign: Campaign) -> bool:
    """No accepted or submitted assignment left, and enough reviewed ones (a rejected one
    counts when it keeps its slot, i.e. unless the campaign re-publishes rejected work)."""
    counts = dict(
        Assignment.objects.filter(hit=hit)
        .order_by()
        .values_list("status")
        .annotate(n=Count("id"))
        .values_list("status", "n")
    )
    if counts.get(S.ACCEPTED, 0) or counts.get(S.SUBMITTED, 0):
        return False
    reviewed = counts.get(S.APPROVED, 0)
    if not campaign.republish_rejected:
        reviewed += counts.get(S.REJECTED, 0)
    return reviewed >= campaign.assignments_per_hit


def _approved(hits: list[HIT]) -> dict[int, list[Assignment]]:
    rows = Assignment.objects.filter(hit__in=hits, status=S.APPROVED).order_by("submitted_at", "id")
    out: dict[int, list[Assignment]] = defaultdict(list)
    for row in rows:
        out[row.hit_id].append(row)
    return out


@transaction.atomic
def outline_image_advance(*, assignment: Assignment) -> OutlineStep:
    """After a review of ``assignment``: retire its image, re-post it, or wait (see module)."""
    row = Assignment.objects.select_related("hit__campaign").get(pk=assignment.pk)
    campaign = row.hit.campaign
    if campaign.kind != KIND or row.hit.is_gold:
        return OutlineStep("skipped")
    image_id = int(row.hit.payload["image_id"])
    hits = list(image_hits(campaign=campaign, image_id=image_id).select_for_update())
    rounds = len(hits)
    if not all(hit_complete(hit=h, campaign=campaign) for h in hits):
        return OutlineStep("waiting", image_id, rounds)
    config = clean_config(campaign.config)
    approved = _approved(hits)
    flags = [
        bool((a.answer or {}).get("all_done"))
        for a in sorted(
            (a for h in hits for a in approved[h.pk]), key=lambda a: (a.submitted_at, a.pk)
        )
    ]
    if image_done(flags, rule=config["all_done_rule"], k=config["all_done_k"]):
        return OutlineStep("done", image_id, rounds)
    if rounds >= config["max_rounds"]:
        return OutlineStep("max_rounds", image_id, rounds)
    history = [(h.payload, [a.answer for a in approved[h.pk]]) for h in hits]
    payload = {
        "image_id": image_id,
        "outlines_so_far": next_outlines_so_far(history, match_iou=config["match_iou"]),
    }
    try:
        (new_hit,) = hits_add(campaign=campaign, items=[HitItem(payload=payload)])
    except CampaignStateError:
        return OutlineStep("closed", image_id, rounds)
    return OutlineStep("reposted", image_id, rounds + 1, new_hit)


# --------------------------------------------------------------------------- COCO


def _answers_standing(hit: HIT) -> list[Any]:
    """The approved answers of ``hit`` (prefetched as ``approved``), or a supervisor's."""
    try:
        decided = hit.adjudication
    except ObjectDoesNotExist:
        return [a.answer for a in hit.approved]
    return [decided.answer] if decided.answer is not None else []


def outline_campaign_coco(
    *, campaign: Campaign, segmentation: Literal["rle", "polygon"] = "rle"
) -> dict[str, Any]:
    """The campaign's consensus objects as a COCO *instances* document.

    One COCO image per outlined image (its id is the image's id in the images app, the
    file name its stored name), one annotation per consensus object over all the image's
    rounds (:func:`hits.kinds.outline.image_objects`), its category from the object's name,
    ``score`` the agreement and ``support`` the number of workers. ``segmentation``:
    compressed RLE (exact) or polygons traced from the mask. Gold HITs are left out, and so
    are outlines a robot gave with the first HIT (they are not the workers' work). A HIT a
    supervisor decided counts with the decided answer only (none after *reject all*).
    """
    if campaign.kind != KIND:
        raise ValueError(f"campaign {campaign.pk} is a {campaign.kind!r} campaign, not outline")
    config = clean_config(campaign.config)
    approved = Assignment.objects.filter(status=S.APPROVED).order_by("submitted_at", "id")
    hits = (
        HIT.objects.filter(campaign=campaign, is_gold=False)
        .select_related("adjudication")
        .prefetch_related(Prefetch("assignments", queryset=approved, to_attr="approved"))
        .order_by("id")
    )
    by_image: dict[int, list[HIT]] = defaultdict(list)
    for hit in hits:
        by_image[int(hit.payload["image_id"])].append(hit)
    names = {i.pk: os.path.basename(i.file.name) for i in Image.objects.filter(pk__in=by_image)}
    builder = CocoBuilder(
        info={
            "description": f"outline consensus of campaign {campaign.pk}: {campaign.title}",
            "version": "1",
        }
    )
    for image_id, image_hit_list in by_image.items():
        first = image_hit_list[0].payload
        builder.add_image(
            names.get(image_id, f"image-{image_id}"),
            int(first["width"]),
            int(first["height"]),
            image_id=image_id,
        )
        history = [(h.payload, _answers_standing(h)) for h in image_hit_list]
        for obj in image_objects(history, match_iou=config["match_iou"]):
            builder.add_annotation(
                image_id,
                obj.name or UNNAMED,
                obj.mask,
                segmentation=segmentation,
                score=round(obj.agreement, 4),
                extra={"support": obj.support},
            )
    return builder.to_dict()
