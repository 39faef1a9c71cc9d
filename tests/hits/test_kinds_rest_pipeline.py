"""Robot REST for outline/group/grade (grading campaigns, the consensus endpoint with COCO
RLE checked by pycocotools) and the pipeline outline -> group -> clusters, which advances
when each stage's campaign is complete, idempotently, and recovers from a lost task."""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest
from PIL import Image as PILImage
from pycocotools import mask as cocomask
from rest_framework.test import APIClient

from crowdplatform.media.models import Image
from crowdplatform.media.services import image_store
from crowdplatform.quality.geometry import iou, rasterize_polygon
from crowdplatform.webhooks.models import WebhookDelivery
from hits.models import HIT, Assignment, Campaign, Pipeline
from hits.services import assignment_accept, assignment_approve, assignment_submit
from hits.services.pipelines import NEUTRAL, crop_windows, pipeline_advance
from hits.tasks import pipelines_sweep
from tests.factories import UserFactory, robot_with_token

pytestmark = pytest.mark.django_db
W, H = 120, 90


def api_for(token: str) -> APIClient:
    api = APIClient()
    api.credentials(HTTP_AUTHORIZATION=f"Token {token}")
    return api


def picture() -> bytes:
    """Light background with two blue discs of different sizes (so the crops differ)."""
    img = PILImage.new("RGB", (W, H), (230, 230, 230))
    pixels = img.load()
    for x in range(W):
        for y in range(H):
            if (x - 30) ** 2 + (y - 40) ** 2 < 15**2 or (x - 85) ** 2 + (y - 45) ** 2 < 12**2:
                pixels[x, y] = (20, 40, 200)
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue()


def circle(cx, cy, r, n=32, dx=0.0):
    return [
        [
            round(cx + dx + r * math.cos(2 * math.pi * k / n), 2),
            round(cy + r * math.sin(2 * math.pi * k / n), 2),
        ]
        for k in range(n)
    ]


def do(hit, answer) -> Assignment:
    a = assignment_accept(hit=hit, worker=UserFactory(password=None))
    return assignment_submit(assignment=a, answer=answer)


def two_cups(dx: float = 0.0) -> dict:
    return {
        "polygons": [
            {"name": "cup", "points": circle(30, 40, 15, dx=dx)},
            {"name": "cup", "points": circle(85, 45, 12, dx=-dx)},
        ],
        "all_done": True,
    }


# --------------------------------------------------------------------------- grading


def test_robot_creates_a_grading_campaign_from_items_and_strangers_get_404():
    robot, token = robot_with_token()
    _, other_token = robot_with_token()
    items = [{"id": f"m{i}", "kind": "image", "url": f"/media/m{i}.png"} for i in range(8)]
    response = api_for(token).post(
        "/api/v1/campaigns/grading/",
        {"items": items, "set_size": 4, "repeats": 3, "seed": 1, "publish": True},
        format="json",
    )
    assert response.status_code == 201, response.content
    body = response.json()
    assert body["kind"] == "grade" and body["status"] == "published"
    shown: dict[str, int] = {}
    for payload in HIT.objects.filter(campaign_id=body["id"]).values_list("payload", flat=True):
        ids = [it["id"] for it in payload["items"]]
        assert len(ids) == len(set(ids)) == 4
        for i in ids:
            shown[i] = shown.get(i, 0) + 1
    assert shown == {f"m{i}": 3 for i in range(8)}
    bad = api_for(token).post(
        "/api/v1/campaigns/grading/", {"items": items[:5], "set_size": 4}, format="json"
    )
    assert bad.status_code == 400 and "set_size" in bad.json()
    assert Campaign.objects.count() == 1
    consensus = api_for(other_token).get(f"/api/v1/campaigns/{body['id']}/consensus/")
    assert consensus.status_code == 404
    mine = api_for(token).get(f"/api/v1/campaigns/{body['id']}/consensus/")
    assert mine.status_code == 200 and mine.json()["kind"] == "grade"


def test_grade_consensus_reports_winners_and_unusable():
    robot, token = robot_with_token()
    items = [
        {"id": f"m{i}", "kind": "image", "url": f"/media/m{i}.png", "group": "cup"}
        for i in range(4)
    ]
    created = api_for(token).post(
        "/api/v1/campaigns/grading/",
        {"items": items, "repeats": 1, "publish": True, "assignments_per_hit": 2},
        format="json",
    )
    hit = HIT.objects.get(campaign_id=created.json()["id"])
    for grades in ({"m0": 5, "m1": 3, "m2": 2, "m3": 1}, {"m0": 4, "m1": 3, "m2": 2, "m3": 1}):
        assignment_approve(assignment=do(hit, {"grades": grades}))
    body = api_for(token).get(f"/api/v1/campaigns/{hit.campaign_id}/consensus/").json()
    assert body["winners"]["cup"]["item"] == "m0"
    assert body["unusable"] == ["cup"]  # the best mean, 4.5, is below 6
    assert body["items"]["m0"]["mean"] == 4.5


# --------------------------------------------------------------------------- outline COCO


def test_outline_consensus_endpoint_gives_coco_rle_that_pycocotools_decodes():
    robot, token = robot_with_token()
    image, _ = image_store(upload=picture(), client=robot)
    created = api_for(token).post(
        "/api/v1/campaigns/",
        {
            "kind": "outline",
            "title": "Outline the cups",
            "reward": "0.05",
            "assignments_per_hit": 3,
            "assignment_duration_seconds": 600,
            "lifetime_seconds": 86400,
            "auto_approval_delay_seconds": 3600,
            "payloads": [{"image_id": image.pk}],
            "publish": True,
        },
        format="json",
    )
    assert created.status_code == 201, created.content
    hit = HIT.objects.get(campaign_id=created.json()["id"])
    for dx in (-1.5, 0.0, 1.5):
        assignment_approve(assignment=do(hit, two_cups(dx)))
    body = api_for(token).get(f"/api/v1/campaigns/{hit.campaign_id}/consensus/").json()
    coco = body["coco"]
    assert [img["id"] for img in coco["images"]] == [image.pk]
    assert [c["name"] for c in coco["categories"]] == ["cup"]
    assert len(coco["annotations"]) == 2
    truths = [
        rasterize_polygon(circle(30, 40, 15), H, W),
        rasterize_polygon(circle(85, 45, 12), H, W),
    ]
    for ann in coco["annotations"]:
        rle = dict(ann["segmentation"])
        rle["counts"] = rle["counts"].encode()
        decoded = cocomask.decode(rle).astype(bool)
        assert decoded.shape == (H, W)
        assert int(cocomask.area(rle)) == ann["area"] == int(decoded.sum())
        assert max(iou(decoded, t) for t in truths) >= 0.9
        again = cocomask.encode(np.asfortranarray(decoded.astype(np.uint8)))
        assert again["counts"].decode() == ann["segmentation"]["counts"]  # round trip
    assert body["hits"][0]["aggregate"]["objects"][0]["mask"]["size"] == [H, W]


# --------------------------------------------------------------------------- pipeline


def test_crop_windows_cover_every_crop_and_overlap():
    ids = [f"c{i}" for i in range(47)]
    windows = crop_windows(ids)
    assert all(len(w) == 20 for w in windows)
    assert set().union(*windows) == set(ids)
    assert all(len(set(a) & set(b)) >= 5 for a, b in zip(windows, windows[1:], strict=False))
    assert crop_windows(ids[:7]) == [ids[:7]]


def test_pipeline_outlines_then_groups_then_returns_clusters(django_capture_on_commit_callbacks):
    robot, token = robot_with_token()
    _, other_token = robot_with_token()
    image, _ = image_store(upload=picture(), client=robot)
    response = api_for(token).post(
        "/api/v1/pipelines/",
        {
            "image_ids": [image.pk],
            "title": "cups",
            "group_config": {"min_size": 2},
            "outline": {"assignments_per_hit": 2},
            "group": {"assignments_per_hit": 2},
            "callback_url": "https://robot.example.org/hook",
        },
        format="json",
    )
    assert response.status_code == 201, response.content
    pipeline = Pipeline.objects.get(pk=response.json()["id"])
    assert pipeline.stage == "outline" and pipeline.outline_campaign.status == "published"
    assert api_for(other_token).get(f"/api/v1/pipelines/{pipeline.pk}/").status_code == 404

    outline_hit = HIT.objects.get(campaign=pipeline.outline_campaign)
    images_before = Image.objects.count()
    with django_capture_on_commit_callbacks(execute=True):
        for dx in (-1.0, 1.0):
            assignment_approve(assignment=do(outline_hit, two_cups(dx)))
    pipeline.refresh_from_db()
    assert pipeline.stage == "group", pipeline.error
    assert pipeline.outline_campaign.status == "finished"
    assert Image.objects.count() == images_before + 2  # one stored crop per object
    crop = Image.objects.get(pk=pipeline.crops[0]["image_id"])
    with crop.file.open("rb") as fh:
        pixels = np.asarray(PILImage.open(fh).convert("RGB"))
    assert tuple(pixels[0, 0]) == NEUTRAL  # outside the mask: neutral grey
    centre = pixels[pixels.shape[0] // 2, pixels.shape[1] // 2]
    assert tuple(centre) == (20, 40, 200)  # inside: the object's own pixels
    (group_hit,) = HIT.objects.filter(campaign=pipeline.group_campaign)
    ids = [c["id"] for c in group_hit.payload["crops"]]
    assert ids == [f"mask:{image.pk}:0", f"mask:{image.pk}:1"]
    assert pipeline_advance(pipeline_id=pipeline.pk) == "waiting"

    with django_capture_on_commit_callbacks(execute=True):
        for _ in range(2):
            assignment_approve(assignment=do(group_hit, {"bins": [ids]}))
    pipeline.refresh_from_db()
    assert (pipeline.stage, pipeline.status) == ("done", "done")
    assert pipeline.clusters["clusters"] == [sorted(ids)] or pipeline.clusters["clusters"] == [ids]
    body = api_for(token).get(f"/api/v1/pipelines/{pipeline.pk}/").json()
    assert body["stage"] == "done" and len(body["clusters"]["clusters"]) == 1
    delivery = WebhookDelivery.objects.get(event="pipeline.finished")
    assert delivery.subject == f"pipeline:{pipeline.pk}"
    assert json.loads(delivery.body)["pipeline"]["clusters"] == pipeline.clusters["clusters"]
    finished = set(
        WebhookDelivery.objects.filter(event="campaign.finished").values_list("subject", flat=True)
    )  # both stages' campaigns told the robot too
    assert finished == {
        f"campaign:{pipeline.outline_campaign_id}",
        f"campaign:{pipeline.group_campaign_id}",
    }
    # idempotent: advancing again changes nothing and sends nothing twice
    assert pipeline_advance(pipeline_id=pipeline.pk) == "done"
    assert Campaign.objects.filter(kind="group").count() == 1
    assert WebhookDelivery.objects.filter(event="pipeline.finished").count() == 1


def test_a_lost_task_is_made_up_by_the_sweeper():
    robot, _ = robot_with_token()
    image, _ = image_store(upload=picture(), client=robot)
    from hits.services.pipelines import pipeline_create

    pipeline = pipeline_create(
        owner_client=robot, image_ids=[image.pk], outline={"assignments_per_hit": 1}
    )
    hit = HIT.objects.get(campaign=pipeline.outline_campaign)
    assignment_approve(assignment=do(hit, two_cups()))  # on-commit task never runs here
    pipeline.refresh_from_db()
    assert pipeline.stage == "outline"
    assert pipelines_sweep.apply().get() == 1
    pipeline.refresh_from_db()
    assert pipeline.stage == "group"
    assert pipelines_sweep.apply().get() == 0  # nothing more to do until the bins are in
    assert Campaign.objects.filter(kind="group").count() == 1


def test_pipeline_input_is_checked_and_names_the_field():
    robot, token = robot_with_token()
    other, _ = robot_with_token()
    theirs, _ = image_store(upload=picture(), client=other)
    api = api_for(token)
    assert "image_ids" in api.post("/api/v1/pipelines/", {}, format="json").json()
    foreign = api.post("/api/v1/pipelines/", {"image_ids": [theirs.pk]}, format="json")
    assert (
        foreign.status_code == 400
        and "payloads[0].image_id" in str(foreign.json())
        or (foreign.status_code == 400 and "image_id" in str(foreign.json()))
    )
    mine, _ = image_store(upload=picture(), client=robot)
    bad = api.post(
        "/api/v1/pipelines/", {"image_ids": [mine.pk], "group": {"reward": "-1"}}, format="json"
    )
    assert bad.status_code == 400 and "group.reward" in bad.json()
    assert not Pipeline.objects.exists() and not Campaign.objects.exists()
