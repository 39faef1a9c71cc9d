"""Demo content of the outline, group and grade kinds, and a supervisor (``load_demo``).

* "Outline the objects on the table" -- an outline campaign of the demo robot on three
  generated pictures (a few coloured shapes on a table top);
* "Sort the objects" -- a group campaign of the demo robot: twelve masked crops of three
  kinds of object (cut out on the neutral grey of the pipeline);
* "Grade eight houses" -- a grade campaign of the requester over eight house models, each
  shown three times in sets of four; three demo graders disagree on one set, so the
  adjudication queue has an item;
* the account ``supervisor`` (password :data:`SUPERVISOR_PASSWORD`), a supervisor of the
  requester's and the demo robot's campaigns.

Everything is made once: a campaign that exists (by title and owner) is left alone.
"""

from __future__ import annotations

import io
from datetime import timedelta
from decimal import Decimal
from typing import Any

from django.contrib.auth import get_user_model
from PIL import Image as PILImage
from PIL import ImageDraw

from crowdplatform.accounts.models import WorkerProfile
from crowdplatform.media.services import image_store

from .models import HIT, Assignment, Campaign
from .services import HitItem, assignment_accept, assignment_submit, campaign_create
from .services.grading import grading_campaign_create
from .services.pipelines import NEUTRAL
from .services.supervision import supervisor_grant

SUPERVISOR_PASSWORD = "supervisor-demo-2026"  # noqa: S105 - demo only (load_demo refuses prod)
TABLE = (222, 205, 178)
SHAPES = {
    "cup": ((200, 40, 40), "ellipse"),
    "box": ((40, 90, 200), "rectangle"),
    "ball": ((40, 160, 60), "ellipse"),
}


def _png(img: PILImage.Image) -> bytes:
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue()


def table_picture(variant: int, width: int = 320, height: int = 240) -> bytes:
    """A table top with three shapes whose places depend on ``variant``."""
    img = PILImage.new("RGB", (width, height), TABLE)
    draw = ImageDraw.Draw(img)
    for n, (colour, shape) in enumerate(SHAPES.values()):
        x = 30 + ((n * 97 + variant * 41) % (width - 110))
        y = 30 + ((n * 61 + variant * 53) % (height - 100))
        box = (x, y, x + 60 + 10 * n, y + 50 + 5 * variant)
        getattr(draw, shape)(box, fill=colour)
    return _png(img)


def object_crop(name: str, variant: int) -> bytes:
    """One object of ``name`` on the neutral grey, size and shade varying."""
    colour, shape = SHAPES[name]
    size = 56 + 6 * variant
    img = PILImage.new("RGB", (size, size), NEUTRAL)
    shade = tuple(max(0, min(255, c + 12 * (variant - 2))) for c in colour)
    inset = 4 + variant
    getattr(ImageDraw.Draw(img), shape)((inset, inset, size - inset, size - inset), fill=shade)
    return _png(img)


def _exists(title: str, owner: dict[str, Any]) -> bool:
    return Campaign.objects.filter(title=title, **owner).exists()


TERMS = {
    "assignment_duration": timedelta(minutes=20),
    "lifetime": timedelta(days=30),
    "auto_approval_delay": timedelta(days=3),
}


def _outline(ctx) -> None:
    title, owner = "Outline the objects on the table", {"owner_client": ctx.robot_client}
    if _exists(title, owner):
        return
    images = [image_store(upload=table_picture(v), client=ctx.robot_client)[0] for v in range(3)]
    campaign_create(
        kind="outline",
        title=title,
        description="Draw a polygon around each object on the table and name it.",
        instructions="Click around an object, close the outline on the first point, type its "
        "name. Tick all done when every object is outlined.",
        reward=Decimal("0.12"),
        assignments_per_hit=3,
        items=[HitItem(payload={"image_id": i.pk}) for i in images],
        publish=True,
        **TERMS,
        **owner,
    )
    ctx.say(f"HITs: campaign “{title}” (outline) with {len(images)} HITs.")


def _group(ctx) -> None:
    title, owner = "Sort the objects", {"owner_client": ctx.robot_client}
    if _exists(title, owner):
        return
    crops = []
    for name in SHAPES:
        for variant in range(4):
            image, _ = image_store(upload=object_crop(name, variant), client=ctx.robot_client)
            crops.append({"id": f"demo:{name}:{variant}", "image_id": image.pk})
    order = [crops[i] for i in (0, 4, 8, 1, 5, 9, 2, 6, 10, 3, 7, 11)]  # mixed in the tray
    campaign_create(
        kind="group",
        title=title,
        description="Put pictures of the same kind of object into the same bin.",
        instructions="Make a bin per kind of object and drag every picture into one.",
        reward=Decimal("0.10"),
        assignments_per_hit=3,
        config={"min_size": 3},
        items=[HitItem(payload={"crops": order})],
        publish=True,
        **TERMS,
        **owner,
    )
    ctx.say(f"HITs: campaign “{title}” (group) with 1 HIT of {len(order)} crops.")


def _graders(n: int) -> list[Any]:
    users = []
    for i in range(n):
        user, created = get_user_model().objects.get_or_create(username=f"demo-grader-{i + 1}")
        if created:
            user.set_unusable_password()
            user.save(update_fields=["password"])
        WorkerProfile.objects.get_or_create(user=user, defaults={"display_name": user.username})
        users.append(user)
    return users


def _grade(ctx, house_grid) -> None:
    title, owner = "Grade eight houses", {"owner_user": ctx.requester}
    if _exists(title, owner):
        return
    items = [
        {"id": f"demo:house:{i + 1}", "kind": "grid", "grid": house_grid(i), "group": "house"}
        for i in range(8)
    ]
    campaign = grading_campaign_create(
        owner_user=ctx.requester,
        items=items,
        set_size=4,
        repeats=3,
        seed=7,
        title=title,
        assignments_per_hit=3,
        publish=True,
        lifetime=timedelta(days=30),
    )
    hit = HIT.objects.filter(campaign=campaign).order_by("id").first()
    ids = [it["id"] for it in hit.payload["items"]]
    opinions = ([9, 5, 3, 6], [8, 4, 3, 7], [2, 9, 8, 3])  # the third grader disagrees
    for grader, grades in zip(_graders(3), opinions, strict=True):
        if Assignment.objects.filter(hit=hit, worker=grader).exists():
            continue
        assignment = assignment_accept(hit=hit, worker=grader)
        assignment_submit(
            assignment=assignment, answer={"grades": dict(zip(ids, grades, strict=True))}
        )
    ctx.say(f"HITs: campaign “{title}” (grade) with {campaign.hits.count()} HITs.")


def _supervisor(ctx) -> None:
    user, created = get_user_model().objects.get_or_create(username="supervisor")
    if created:
        user.set_password(SUPERVISOR_PASSWORD)
        user.save(update_fields=["password"])
    WorkerProfile.objects.get_or_create(user=user, defaults={"display_name": "Supervisor"})
    supervisor_grant(worker=user, requester_user=ctx.requester, note="demo")
    supervisor_grant(worker=user, requester_client=ctx.robot_client, note="demo")
    if created:
        ctx.say(
            f"HITs: supervisor account “supervisor” ({SUPERVISOR_PASSWORD}): "
            "adjudication queue at /hits/supervise/."
        )


def load(ctx, house_grid) -> None:
    _outline(ctx)
    _group(ctx)
    _grade(ctx, house_grid)
    _supervisor(ctx)
