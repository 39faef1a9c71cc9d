"""Demo content of the label system (``python manage.py load_demo``; idempotent).

Two platform attribute groups with ground truth drawn by :mod:`tilegame.demo_images`:

* ``stiffness`` -- soft (sponge, pillow, towel), medium (ball, orange, rubber duck),
  hard (block, mug, brick); 6 ground-truth images per attribute;
* ``object-type`` -- fork, knife, spoon (*cutlery*), plate, bowl, cup (*dishware*),
  bottle, can, jar (*container*); 5 ground-truth images per attribute;

and a few open label requests from the demo robot client. Images are content-addressed
and every label is looked up before it is created, so a second run adds nothing.
"""

from __future__ import annotations

from crowdplatform.labels.demo_images import render
from crowdplatform.labels.models import Attribute, AttributeGroup, Label
from crowdplatform.labels.services import (
    attribute_group_create,
    ground_truth_create,
    image_store,
    label_request_create,
)

STIFFNESS = {
    "soft": ["sponge", "pillow", "towel"],
    "medium": ["ball", "orange", "duck"],
    "hard": ["block", "mug", "brick"],
}
OBJECT_TYPES = {
    "fork": "cutlery",
    "knife": "cutlery",
    "spoon": "cutlery",
    "plate": "dishware",
    "bowl": "dishware",
    "cup": "dishware",
    "bottle": "container",
    "can": "container",
    "jar": "container",
}
#: (group, kind drawn, variant, hints) of the demo robot's open requests.
REQUESTS = [
    ("stiffness", "pillow", 50, []),
    ("stiffness", "mug", 51, []),
    ("stiffness", "duck", 52, ["medium", "soft"]),
    ("object-type", "spoon", 50, []),
    ("object-type", "bottle", 51, ["bottle", "can", "jar"]),
    ("object-type", "bowl", 52, []),
]
FULL = [0, 0, 128, 128]


def _group(name: str, description: str, attributes: list[tuple[str, str]]) -> AttributeGroup:
    group = AttributeGroup.objects.filter(name=name, owner__isnull=True).first()
    if group is None:
        return attribute_group_create(
            owner=None, name=name, description=description, attributes=attributes
        )
    for attribute, supercategory in attributes:  # a group edited in the admin: fill gaps
        Attribute.objects.get_or_create(
            group=group, name=attribute, defaults={"supercategory": supercategory}
        )
    return group


def _ground_truth(group: AttributeGroup, attribute: str, kind: str, variant: int) -> bool:
    image, _ = image_store(upload=render(kind, variant), client=None)
    if Label.objects.filter(group=group, image=image, status=Label.Status.GROUND_TRUTH).exists():
        return False
    ground_truth_create(group=group, attribute=attribute, bbox=FULL, image=image)
    return True


def load(ctx) -> None:
    stiffness = _group(
        "stiffness",
        "How hard an object feels when grasped (seed 001: the exoskeleton glove).",
        [(name, "") for name in STIFFNESS],
    )
    object_type = _group(
        "object-type",
        "What the object is; super-categories group similar classes.",
        list(OBJECT_TYPES.items()),
    )
    added = 0
    for attribute, kinds in STIFFNESS.items():
        for kind in kinds:
            for variant in range(2):
                added += _ground_truth(stiffness, attribute, kind, variant)
    for attribute in OBJECT_TYPES:
        for variant in range(5):
            added += _ground_truth(object_type, attribute, attribute, variant)

    groups = {"stiffness": stiffness, "object-type": object_type}
    client = ctx.robot_client
    requested = 0
    for group_name, kind, variant, hints in REQUESTS:
        image, _ = image_store(upload=render(kind, variant), client=client)
        group = groups[group_name]
        if Label.objects.filter(owner=client, group=group, image=image).exists():
            continue
        label_request_create(client=client, group=group, bbox=FULL, image=image, hints=hints)
        requested += 1
    ctx.say(
        f"labels: groups stiffness and object-type; {added} ground-truth labels and "
        f"{requested} open requests added."
    )
