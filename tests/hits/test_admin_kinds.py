"""The admin of the outline/group/grade kinds: bulk image upload to an outline campaign,
the COCO export action, supervisor grants made by a requester, the decisions (read only),
and a pipeline started from the admin."""

from __future__ import annotations

import io
import json
import math
from datetime import timedelta
from decimal import Decimal

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile
from django.test import Client
from PIL import Image as PILImage
from pycocotools import mask as cocomask

from crowdplatform.media.services import image_store
from hits.models import HIT, Campaign, Pipeline, SupervisorGrant
from hits.services import (
    HitItem,
    assignment_accept,
    assignment_approve,
    assignment_submit,
    campaign_create,
)
from tests.factories import RobotClientFactory, UserFactory

pytestmark = pytest.mark.django_db
TERMS = {
    "reward": Decimal("0.10"),
    "assignments_per_hit": 2,
    "assignment_duration": timedelta(minutes=10),
    "lifetime": timedelta(days=7),
    "auto_approval_delay": timedelta(days=3),
}


def png(colour, size=(64, 48)) -> bytes:
    buf = io.BytesIO()
    PILImage.new("RGB", size, colour).save(buf, format="PNG")
    return buf.getvalue()


@pytest.fixture
def desk(requester) -> Client:
    client = Client()
    client.force_login(requester)
    return client


def outline_campaign(requester, **kw):
    return campaign_create(kind="outline", title="Outline", owner_user=requester, **TERMS, **kw)


def test_images_are_uploaded_in_bulk_to_an_outline_campaign_one_hit_each(desk, requester):
    robot = RobotClientFactory(owner=requester)
    campaign = outline_campaign(requester)
    url = f"/admin/hits/campaign/{campaign.pk}/images/"
    page = desk.get(url).content.decode()
    assert 'name="images"' in page and "multiple" in page
    files = [
        SimpleUploadedFile(f"p{i}.png", png((i * 40, 10, 10)), content_type="image/png")
        for i in range(3)
    ]
    response = desk.post(url, {"images": files, "client": robot.pk})
    assert response.status_code == 302
    payloads = list(HIT.objects.filter(campaign=campaign).values_list("payload", flat=True))
    assert len(payloads) == 3 and all((p["width"], p["height"]) == (64, 48) for p in payloads)
    # a broken file stores nothing and names the image
    bad = desk.post(
        url,
        {
            "images": [
                SimpleUploadedFile("ok.png", png((1, 2, 3)), content_type="image/png"),
                SimpleUploadedFile("junk.png", b"not an image", content_type="image/png"),
            ],
            "client": robot.pk,
        },
    )
    assert bad.status_code == 200 and "image 2 (junk.png)" in bad.content.decode()
    assert HIT.objects.filter(campaign=campaign).count() == 3


def test_another_requesters_robot_cannot_be_picked(desk, requester, other_requester):
    theirs = RobotClientFactory(owner=other_requester)
    campaign = outline_campaign(requester)
    response = desk.post(
        f"/admin/hits/campaign/{campaign.pk}/images/",
        {
            "images": [SimpleUploadedFile("a.png", png((5, 5, 5)), content_type="image/png")],
            "client": theirs.pk,
        },
    )
    assert response.status_code == 200 and not HIT.objects.exists()


def circle(cx, cy, r, n=24, dx=0.0):
    return [
        [
            round(cx + dx + r * math.cos(2 * math.pi * k / n), 2),
            round(cy + r * math.sin(2 * math.pi * k / n), 2),
        ]
        for k in range(n)
    ]


def test_coco_export_action_downloads_the_consensus(desk, requester):
    robot = RobotClientFactory(owner=requester)
    image, _ = image_store(upload=png((9, 9, 9), size=(100, 80)), client=robot)
    campaign = outline_campaign(
        requester, items=[HitItem(payload={"image_id": image.pk})], publish=True
    )
    hit = HIT.objects.get(campaign=campaign)
    for dx in (0.0, 1.0):
        a = assignment_accept(hit=hit, worker=UserFactory(password=None))
        answer = {
            "polygons": [{"name": "plate", "points": circle(50, 40, 20, dx=dx)}],
            "all_done": True,
        }
        assignment_approve(assignment=assignment_submit(assignment=a, answer=answer))
    response = desk.post(
        "/admin/hits/campaign/",
        {"action": "export_coco", "_selected_action": [campaign.pk]},
    )
    assert response.status_code == 200
    assert response["Content-Disposition"].startswith('attachment; filename="coco-campaign-')
    document = json.loads(response.content)
    assert [c["name"] for c in document["categories"]] == ["plate"]
    (ann,) = document["annotations"]
    rle = {**ann["segmentation"], "counts": ann["segmentation"]["counts"].encode()}
    assert int(cocomask.area(rle)) == ann["area"] > 1000
    # a non-outline selection is refused with a message
    other = Campaign.objects.create(kind="yesno", title="yn", owner_user=requester, **TERMS)
    refused = desk.post(
        "/admin/hits/campaign/",
        {"action": "export_coco", "_selected_action": [other.pk]},
        follow=True,
    )
    assert "Select exactly one outline campaign" in refused.content.decode()


def test_a_requester_grants_supervisors_for_their_own_campaigns(desk, requester, other_requester):
    worker = UserFactory(username="trusted")
    response = desk.post(
        "/admin/hits/supervisorgrant/add/", {"username": worker.username, "note": "careful"}
    )
    assert response.status_code == 302
    grant = SupervisorGrant.objects.get()
    assert (grant.worker, grant.requester_user) == (worker, requester)
    unknown = desk.post("/admin/hits/supervisorgrant/add/", {"username": "nobody"})
    assert "No worker is called" in unknown.content.decode()
    other = Client()
    other.force_login(other_requester)
    assert "trusted" not in other.get("/admin/hits/supervisorgrant/").content.decode()


def test_a_pipeline_is_started_from_the_admin(desk, requester):
    robot = RobotClientFactory(owner=requester)
    image, _ = image_store(upload=png((30, 60, 90)), client=robot)
    page = desk.get("/admin/hits/pipeline/add/").content.decode()
    assert f'value="{image.pk}"' in page
    response = desk.post(
        "/admin/hits/pipeline/add/",
        {"title": "Kitchen", "images": [image.pk], "min_size": 2, "assignments_per_hit": 1},
    )
    assert response.status_code == 302, response.content.decode()[:2000]
    pipeline = Pipeline.objects.get()
    assert (pipeline.owner_user, pipeline.stage) == (requester, "outline")
    assert pipeline.outline_campaign.status == "published"
    assert pipeline.settings["group_config"]["min_size"] == 2


def test_the_hit_page_draws_the_consensus(desk, requester):
    crops = [{"id": f"c{i}", "image_url": f"/media/c{i}.png"} for i in range(4)]
    campaign = campaign_create(
        kind="group",
        title="g",
        owner_user=requester,
        items=[HitItem(payload={"crops": crops})],
        publish=True,
        config={"min_size": 2},
        **TERMS,
    )
    hit = HIT.objects.get(campaign=campaign)
    for _ in range(2):
        a = assignment_accept(hit=hit, worker=UserFactory(password=None))
        answer = {"bins": [["c0", "c1"], ["c2", "c3"]]}
        assignment_approve(assignment=assignment_submit(assignment=a, answer=answer))
    page = desk.get(f"/admin/hits/hit/{hit.pk}/change/").content.decode()
    assert page.count('class="group-answer-bin"') == 2
