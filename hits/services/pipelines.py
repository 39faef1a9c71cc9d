"""The pipeline helper: *outline these images -> group the consensus masks -> the clusters*.

A :class:`~hits.models.Pipeline` (made by a robot with ``POST /api/v1/pipelines/`` or by
a requester in the admin) runs two campaigns, each posted when the previous one is done
(seed 002 §III-C):

1. ``outline``: :func:`pipeline_create` posts an outline campaign with one HIT per image
   (images re-posted until all done, :mod:`hits.services.outline`);
2. ``group``: once the outline campaign is complete, every consensus object of every
   image is cut out of its image on a neutral grey background (:func:`mask_crop_png`),
   stored as an image of the images app (linked to the robot client that owns the
   pipeline), and posted as a group campaign: HITs of up to 20 crops. With more crops the
   HITs are windows of 20 that overlap by 5 crops, so neighbouring HITs share crops and
   the correlation clustering over all answers can join their bins (crops that never
   meet in a HIT are joined only through such shared crops);
3. ``done``: once the group campaign is complete, the clusters over every approved
   answer (:func:`hits.kinds.group.group_consensus`, global crop ids ``mask:<image>:<n>``,
   clusters under the group config's ``min_size`` dropped) are stored on the pipeline
   and, for a robot with a ``callback_url``, sent as the ``pipeline.finished`` webhook.

A robot's ``callback_url`` is also each stage campaign's, so the robot hears
``assignment.submitted`` and ``campaign.finished`` of both stages (:mod:`hits.events`).

A stage's campaign is *complete* when it is finished, or when every one of its HITs is
complete (no accepted or submitted work, enough reviewed answers); a complete campaign is
then finished (``campaign.finished`` is sent as usual).

Nothing is lost when a task fails: :func:`pipeline_advance` locks the pipeline row, reads
where it stands and does the next step, so running it twice (or concurrently, or from the
beat sweeper ``hits.pipelines_sweep`` after a lost task) does each step once. Reviews of a
pipeline's campaigns enqueue ``hits.pipeline_advance`` after commit
(:func:`pipeline_nudge`), so the next stage is posted right away.
"""

from __future__ import annotations

import io
import re
from collections import defaultdict
from datetime import timedelta
from decimal import Decimal
from typing import Any

import numpy as np
from django.db import transaction
from django.db.models import Prefetch, Q
from PIL import Image as PILImage

from crowdplatform.celery import app as celery_app
from crowdplatform.core.errors import InvalidInput
from crowdplatform.media.models import Image
from crowdplatform.media.services import image_store
from crowdplatform.media.signing import media_reference
from crowdplatform.webhooks.services import delivery_create
from hits.kinds import KindValidationError
from hits.kinds.group import MAX_CROPS, group_consensus
from hits.kinds.group import clean_config as group_config_clean
from hits.kinds.outline import UNNAMED, image_objects
from hits.kinds.outline import clean_config as outline_config_clean
from hits.models import HIT, Assignment, Campaign, Pipeline

from .campaigns import HitItem, campaign_create, campaign_finish
from .outline import hit_complete

S = Assignment.Status
P = Pipeline
EVENT_PIPELINE_FINISHED = "pipeline.finished"
#: Grey of the background around a cut-out object.
NEUTRAL = (128, 128, 128)
#: Pixels kept around an object's box.
PAD = 4
#: Crops shared by neighbouring group HITs when there are more than 20.
WINDOW_OVERLAP = 5
MAX_IMAGES = 500

#: Campaign fields of both stages unless the caller gives them.
STAGE_DEFAULTS: dict[str, Any] = {
    "reward": "0.05",
    "assignments_per_hit": 3,
    "assignment_minutes": 20,
    "lifetime_days": 7,
    "auto_approval_days": 3,
}


def _stage_fields(settings: dict[str, Any]) -> dict[str, Any]:
    s = {**STAGE_DEFAULTS, **(settings or {})}
    return {
        "reward": Decimal(str(s["reward"])),
        "assignments_per_hit": int(s["assignments_per_hit"]),
        "assignment_duration": timedelta(minutes=int(s["assignment_minutes"])),
        "lifetime": timedelta(days=int(s["lifetime_days"])),
        "auto_approval_delay": timedelta(days=int(s["auto_approval_days"])),
    }


def clean_stage_settings(raw: Any, *, field: str) -> dict[str, Any]:
    """A stage's campaign fields (``reward``, ``assignments_per_hit``, ``assignment_minutes``,
    ``lifetime_days``, ``auto_approval_days``) with defaults; InvalidInput naming the field."""
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise InvalidInput("must be an object", field=field)
    unknown = sorted(set(raw) - set(STAGE_DEFAULTS))
    if unknown:
        raise InvalidInput(f"unknown setting {unknown[0]!r}", field=f"{field}.{unknown[0]}")
    out = {**STAGE_DEFAULTS, **raw}
    bounds = {
        "assignments_per_hit": (1, 50),
        "assignment_minutes": (1, 24 * 60),
        "lifetime_days": (1, 365),
        "auto_approval_days": (0, 30),
    }
    for name, (low, high) in bounds.items():
        value = out[name]
        if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
            raise InvalidInput(f"must be an integer from {low} to {high}", field=f"{field}.{name}")
    try:
        reward = Decimal(str(out["reward"]))
    except ArithmeticError:
        reward = Decimal("-1")
    if not reward.is_finite() or not Decimal("0") <= reward <= Decimal("100"):
        raise InvalidInput("must be an amount from 0 to 100", field=f"{field}.reward")
    out["reward"] = str(reward.quantize(Decimal("0.01")))
    return out


@transaction.atomic
def pipeline_create(
    *,
    image_ids: list[int],
    title: str = "",
    owner_client: Any = None,
    owner_user: Any = None,
    outline_config: dict[str, Any] | None = None,
    group_config: dict[str, Any] | None = None,
    outline: dict[str, Any] | None = None,
    group: dict[str, Any] | None = None,
    callback_url: str = "",
) -> Pipeline:
    """Create a pipeline and post its outline campaign (published at once).

    Raises InvalidInput naming the field (``image_ids``, ``image_ids[2]``, ``outline_config``,
    ``group.reward``...); nothing is stored then.
    """
    if (owner_client is None) == (owner_user is None):
        raise ValueError("a pipeline has exactly one owner: a user or a robot client")
    if not isinstance(image_ids, list) or not 1 <= len(image_ids) <= MAX_IMAGES:
        raise InvalidInput(f"give 1 to {MAX_IMAGES} image ids", field="image_ids")
    if len(set(image_ids)) != len(image_ids):
        raise InvalidInput("an image is listed twice", field="image_ids")
    settings = {
        "outline_config": outline_config_clean(outline_config or {}),
        "group_config": group_config_clean(group_config or {}),
        "outline": clean_stage_settings(outline, field="outline"),
        "group": clean_stage_settings(group, field="group"),
    }
    title = (title or "").strip()[:150] or f"Outline and group {len(image_ids)} images"
    owner = {"owner_client": owner_client, "owner_user": owner_user}
    try:
        campaign = _post_outline(
            title, image_ids, settings, owner, callback_url if owner_client is not None else ""
        )
    except KindValidationError as exc:
        raise KindValidationError(
            {
                re.sub(r"^payloads\[(\d+)\]\.image_id$", r"image_ids[\1]", k): v
                for k, v in exc.errors.items()
            }
        ) from None
    return Pipeline.objects.create(
        title=title,
        image_ids=list(image_ids),
        settings=settings,
        outline_campaign=campaign,
        callback_url=callback_url,
        **owner,
    )


def _post_outline(
    title: str,
    image_ids: list[int],
    settings: dict[str, Any],
    owner: dict[str, Any],
    callback_url: str,
) -> Campaign:
    return campaign_create(
        callback_url=callback_url,
        kind="outline",
        title=f"{title}: outline"[:200],
        description="Outline every object in the image and name it.",
        instructions=(
            "Draw one polygon around each object not outlined yet and type its name. "
            "Tick all done when nothing is left to outline."
        ),
        config=settings["outline_config"],
        items=[HitItem(payload={"image_id": i}) for i in image_ids],
        publish=True,
        **_stage_fields(settings["outline"]),
        **owner,
    )


def campaign_complete(campaign: Campaign) -> bool:
    """Finished, or every (non-gold) HIT complete (see module doc)."""
    if campaign.status == Campaign.Status.FINISHED:
        return True
    hits = list(HIT.objects.filter(campaign=campaign, is_gold=False))
    return bool(hits) and all(hit_complete(hit=h, campaign=campaign) for h in hits)


# --------------------------------------------------------------------------- crops


def mask_crop_png(image: PILImage.Image, mask: np.ndarray, *, pad: int = PAD) -> bytes:
    """The object ``mask`` (H x W, bool) cut out of ``image`` on a neutral grey background,
    cropped to its box plus ``pad`` pixels, as PNG bytes."""
    ys, xs = np.nonzero(mask)
    if ys.size == 0:
        raise ValueError("empty mask")
    top, bottom = max(0, int(ys.min()) - pad), min(mask.shape[0], int(ys.max()) + pad + 1)
    left, right = max(0, int(xs.min()) - pad), min(mask.shape[1], int(xs.max()) + pad + 1)
    rgb = np.asarray(image.convert("RGB"))[top:bottom, left:right]
    keep = mask[top:bottom, left:right, None]
    out = np.where(keep, rgb, np.array(NEUTRAL, dtype=np.uint8)).astype(np.uint8)
    buf = io.BytesIO()
    PILImage.fromarray(out, "RGB").save(buf, format="PNG")
    return buf.getvalue()


def _objects_by_image(campaign: Campaign) -> dict[int, list[Any]]:
    config = outline_config_clean(campaign.config)
    approved = Assignment.objects.filter(status=S.APPROVED).order_by("submitted_at", "id")
    hits = (
        HIT.objects.filter(campaign=campaign, is_gold=False)
        .prefetch_related(Prefetch("assignments", queryset=approved, to_attr="approved"))
        .order_by("id")
    )
    rounds: dict[int, list[HIT]] = defaultdict(list)
    for hit in hits:
        rounds[int(hit.payload["image_id"])].append(hit)
    return {
        image_id: image_objects(
            [(h.payload, [a.answer for a in h.approved]) for h in image_hits],
            match_iou=config["match_iou"],
        )
        for image_id, image_hits in rounds.items()
    }


def crops_cut(pipeline: Pipeline) -> list[dict[str, Any]]:
    """Cut and store a crop per consensus object of the outline stage (module doc)."""
    crops: list[dict[str, Any]] = []
    objects = _objects_by_image(pipeline.outline_campaign)
    images = {i.pk: i for i in Image.objects.filter(pk__in=list(objects))}
    for image_id in sorted(objects):
        source = images.get(image_id)
        if source is None:
            continue
        with source.file.open("rb") as fh:
            picture = PILImage.open(io.BytesIO(fh.read()))
            picture.load()
        for n, obj in enumerate(objects[image_id]):
            mask = obj.mask
            if not mask.any():
                continue
            stored, _ = image_store(
                upload=mask_crop_png(picture, mask), client=pipeline.owner_client
            )
            crops.append(
                {
                    "id": f"mask:{image_id}:{n}",
                    "image_id": stored.pk,
                    "image_url": media_reference(stored.file.name),  # signed when shown
                    "source_image": image_id,
                    "name": obj.name or UNNAMED,
                    "agreement": round(float(obj.agreement), 4),
                    "support": int(obj.support),
                }
            )
    return crops


def crop_windows(ids: list[str], *, size: int = MAX_CROPS, overlap: int = WINDOW_OVERLAP):
    """Windows of ``size`` ids, neighbours sharing ``overlap``; every id in at least one."""
    if len(ids) <= size:
        return [list(ids)]
    step = size - overlap
    windows = []
    start = 0
    while True:
        window = ids[start : start + size]
        if len(window) < size:  # the last window: take the final ``size`` ids
            window = ids[-size:]
        windows.append(window)
        if start + size >= len(ids):
            return windows
        start += step


def _group_payload(crop: dict[str, Any], by_client: bool) -> dict[str, Any]:
    if by_client:
        return {"id": crop["id"], "image_id": crop["image_id"]}
    return {"id": crop["id"], "image_url": crop["image_url"]}


def _post_group(pipeline: Pipeline, crops: list[dict[str, Any]]) -> Campaign:
    by_id = {c["id"]: c for c in crops}
    windows = crop_windows([c["id"] for c in crops])
    by_client = pipeline.owner_client_id is not None
    return campaign_create(
        kind="group",
        title=f"{pipeline.title}: group"[:200],
        description="Sort the objects into bins: one bin per kind of object.",
        instructions="Drag every picture into a bin; pictures of the same object share a bin.",
        config=pipeline.settings.get("group_config") or {},
        items=[
            HitItem(payload={"crops": [_group_payload(by_id[i], by_client) for i in w]})
            for w in windows
        ],
        publish=True,
        owner_client=pipeline.owner_client,
        owner_user=pipeline.owner_user,
        callback_url=pipeline.callback_url if pipeline.owner_client_id else "",
        **_stage_fields(pipeline.settings.get("group") or {}),
    )


def _clusters(pipeline: Pipeline) -> dict[str, Any]:
    answers = list(
        Assignment.objects.filter(
            hit__campaign=pipeline.group_campaign, hit__is_gold=False, status=S.APPROVED
        )
        .order_by("submitted_at", "id")
        .values_list("answer", flat=True)
    )
    cfg = group_config_clean(pipeline.settings.get("group_config") or {})
    result = group_consensus(answers, min_size=cfg["min_size"])
    return {
        "clusters": result["clusters"],
        "dropped": result["dropped"],
        "answers": len(answers),
        "min_size": cfg["min_size"],
    }


def _finish(pipeline: Pipeline, **fields: Any) -> None:
    for name, value in fields.items():
        setattr(pipeline, name, value)
    pipeline.stage = P.Stage.DONE
    pipeline.save()
    if pipeline.owner_client_id and pipeline.callback_url:
        delivery_create(
            client=pipeline.owner_client,
            event=EVENT_PIPELINE_FINISHED,
            subject=f"pipeline:{pipeline.pk}",
            url=pipeline.callback_url,
            data={"pipeline": pipeline_summary(pipeline)},
        )


def pipeline_summary(pipeline: Pipeline) -> dict[str, Any]:
    return {
        "id": pipeline.pk,
        "title": pipeline.title,
        "stage": pipeline.stage,
        "status": pipeline.status,
        "outline_campaign": pipeline.outline_campaign_id,
        "group_campaign": pipeline.group_campaign_id,
        "clusters": (pipeline.clusters or {}).get("clusters"),
        "error": pipeline.error,
    }


@transaction.atomic
def pipeline_advance(*, pipeline_id: int) -> str:
    """Do the pipeline's next step if its stage is complete (idempotent, module doc).

    Returns what happened: ``"waiting"``, ``"grouping"`` (the group campaign was posted),
    ``"done"`` (clusters stored), or the pipeline's status when it no longer runs.
    """
    # No select_related: a step that waited for the lock must see the campaign the step
    # before it posted (a join would be evaluated on the snapshot taken before the wait).
    pipeline = Pipeline.objects.select_for_update().get(pk=pipeline_id)
    if pipeline.status != P.Status.RUNNING:
        return pipeline.status
    if pipeline.stage == P.Stage.OUTLINE:
        outline = pipeline.outline_campaign
        if outline is None:
            pipeline.status, pipeline.error = P.Status.FAILED, "the outline campaign was deleted"
            pipeline.save()
            return pipeline.status
        if not campaign_complete(outline):
            return "waiting"
        campaign_finish(campaign=outline)
        crops = crops_cut(pipeline)
        if len(crops) < 2:
            _finish(
                pipeline,
                crops=crops,
                clusters={"clusters": [], "dropped": [c["id"] for c in crops], "answers": 0},
                status=P.Status.DONE,
            )
            return "done"
        pipeline.crops = crops
        pipeline.group_campaign = _post_group(pipeline, crops)
        pipeline.stage = P.Stage.GROUP
        pipeline.save()
        return "grouping"
    if pipeline.stage == P.Stage.GROUP:
        group = pipeline.group_campaign
        if group is None:
            pipeline.status, pipeline.error = P.Status.FAILED, "the group campaign was deleted"
            pipeline.save()
            return pipeline.status
        if not campaign_complete(group):
            return "waiting"
        campaign_finish(campaign=group)
        _finish(pipeline, clusters=_clusters(pipeline), status=P.Status.DONE)
        return "done"
    return pipeline.status


def pipelines_running_ids() -> list[int]:
    return list(
        Pipeline.objects.filter(status=P.Status.RUNNING).order_by("pk").values_list("pk", flat=True)
    )


def pipeline_nudge(*, campaign_id: int) -> None:
    """After a review of ``campaign_id``'s work: enqueue ``hits.pipeline_advance`` (by name,
    after commit) for the running pipeline whose current stage it is, if any."""
    ids = list(
        Pipeline.objects.filter(status=P.Status.RUNNING)
        .filter(
            Q(stage=P.Stage.OUTLINE, outline_campaign_id=campaign_id)
            | Q(stage=P.Stage.GROUP, group_campaign_id=campaign_id)
        )
        .values_list("pk", flat=True)
    )
    for pk in ids:
        transaction.on_commit(
            lambda pk=pk: celery_app.signature("hits.pipeline_advance").delay(pk), robust=True
        )
