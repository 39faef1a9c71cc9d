"""The label system's demo content: enough ground truth for a game, loads idempotently."""

from __future__ import annotations

import io

import pytest
from PIL import Image as PILImage

from crowdplatform.demo import demo_accounts_ensure
from crowdplatform.labels import demo, selectors
from crowdplatform.labels.models import Attribute, AttributeGroup, Label
from crowdplatform.media.models import Image

pytestmark = pytest.mark.django_db


def _snapshot():
    return (
        AttributeGroup.objects.count(),
        Attribute.objects.count(),
        Image.objects.count(),
        Label.objects.count(),
    )


def test_demo_loads_twice_without_duplicates_and_is_playable(settings):
    ctx = demo_accounts_ensure(stdout=io.StringIO())
    demo.load(ctx)
    first = _snapshot()
    demo.load(ctx)
    assert _snapshot() == first
    files = list((settings.MEDIA_ROOT / "tilegame" / "images").rglob("*.png"))
    assert len(files) == first[2]  # one file per image, none written twice

    stiffness = AttributeGroup.objects.get(name="stiffness", owner__isnull=True)
    assert sorted(stiffness.attributes.values_list("name", flat=True)) == [
        "hard",
        "medium",
        "soft",
    ]
    object_type = AttributeGroup.objects.get(name="object-type", owner__isnull=True)
    supercategories = dict(object_type.attributes.values_list("name", "supercategory"))
    assert supercategories["fork"] == supercategories["spoon"] == "cutlery"
    assert supercategories["plate"] == "dishware" and supercategories["bottle"] == "container"
    for group in (stiffness, object_type):
        playable = selectors.playable_attributes(group=group, min_per_attribute=5)
        assert len(playable) == group.attributes.count()
        opened = selectors.open_requests_for_game(group, playable, 10)
        assert len(opened) >= 2 and all(lb.owner == ctx.robot_client for lb in opened)

    image = Image.objects.first()
    with image.file.open("rb") as f:
        picture = PILImage.open(f)
        assert picture.size == (128, 128) and picture.format == "PNG"


def test_the_demo_robot_sees_its_requests_over_the_api():
    from rest_framework.test import APIClient

    ctx = demo_accounts_ensure(stdout=io.StringIO())
    demo.load(ctx)
    api = APIClient()
    api.credentials(HTTP_AUTHORIZATION=f"Token {ctx.robot_token}")
    listing = api.get("/api/v1/label-requests/?status=request").json()
    assert listing["count"] == len(demo.REQUESTS)
    groups = api.get("/api/v1/attribute-groups/").json()
    assert {g["name"] for g in groups["results"]} >= {"stiffness", "object-type"}
