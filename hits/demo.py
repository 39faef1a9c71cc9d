"""Demo content of the HIT machinery (idempotent; see ``manage.py load_demo``).

* "Build a house for the robot" -- a fully specified build campaign posted by the demo
  robot client (as if through ``POST /api/v1/campaigns/``), four classes, 3 workers each;
* "Rate ten houses" -- a rate campaign of the requester, ten generated house models;
* "Name the parts yourself" -- a partially specified build campaign open only to workers
  who passed the qualification test "Grid basics" (three multiple-choice questions);
* outline, group and grade campaigns and a supervisor account (:mod:`hits.demo_kinds`).

A kind may offer ``example_config()`` / ``example_payloads()``; they are used when present,
otherwise the payloads below (valid per the contract in hits.kinds) are used.
"""

from __future__ import annotations

from datetime import timedelta
from decimal import Decimal
from typing import Any

from . import demo_kinds
from .kinds import KindValidationError, get_kind
from .models import Campaign, QualificationQuestion, QualificationType
from .services import HitItem, RequirementSpec, campaign_create

BUILD_PAYLOADS = [
    {"class_name": "house", "part_names": ["roof", "wall", "window", "door"]},
    {"class_name": "tree", "part_names": ["", "", "crown", "trunk"]},
    {"class_name": "car", "part_names": ["body", "light", "", "wheel"]},
    {"class_name": "person", "part_names": ["body", "head", "leg", "arm"]},
]
PARTIAL_PAYLOADS = [{"class_name": "boat"}, {"class_name": "robot"}, {"class_name": "flower"}]
TEST_QUESTIONS = [
    ("How many blocks of one colour can you place at most?", ["9", "15", "81"], 1),
    ("What should each colour of your model stand for?", ["One part", "Nothing", "A letter"], 0),
    ("How do you remove a block?", ["Reload the page", "Click it again", "You cannot"], 1),
]


def house_grid(variant: int) -> list[int]:
    """A small house: red roof, yellow walls, a blue door; size and place vary."""
    cells = [0] * 81
    width = 3 + variant % 3
    height = 2 + variant % 2
    left = variant % 3
    top = 2 + variant % 2
    for c in range(left, left + width):
        cells[(top - 1) * 9 + c] = 1  # roof
        for r in range(top, top + height):
            cells[r * 9 + c] = 2  # wall
    door = left + width // 2
    cells[(top + height - 1) * 9 + door] = 4
    if variant >= 5:  # a window on the bigger houses
        cells[top * 9 + left] = 3
    return cells


RATE_PAYLOADS = [
    {
        "class_name": "house",
        "models": [{"id": f"demo:house:{i + 1}", "grid": house_grid(i)} for i in range(10)],
    }
]


def _examples(kind_name: str, config: dict[str, Any], payloads: list[dict[str, Any]]):
    kind = get_kind(kind_name)
    example_config = getattr(kind, "example_config", None)
    example_payloads = getattr(kind, "example_payloads", None)
    if callable(example_config) and callable(example_payloads):
        try:
            return example_config(), list(example_payloads())
        except (KindValidationError, TypeError, ValueError):
            pass
    return config, payloads


def _campaign(ctx, *, title: str, kind: str, owner: dict[str, Any], **fields: Any) -> Campaign:
    existing = Campaign.objects.filter(title=title, **owner).first()
    if existing is not None:
        return existing
    campaign = campaign_create(
        kind=kind,
        title=title,
        reward=fields.pop("reward", Decimal("0.10")),
        assignments_per_hit=fields.pop("assignments_per_hit", 3),
        assignment_duration=timedelta(minutes=20),
        lifetime=timedelta(days=30),
        auto_approval_delay=timedelta(days=3),
        publish=True,
        **owner,
        **fields,
    )
    n = campaign.hits.count()
    ctx.say(f"HITs: campaign “{title}” ({kind}) with {n} HIT{'s' if n != 1 else ''}.")
    return campaign


def _qualification_test(ctx) -> QualificationType:
    qtype, created = QualificationType.objects.get_or_create(
        name="Grid basics",
        defaults={
            "description": "Three questions about the block-building grid.",
            "owner_user": ctx.requester,
            "pass_mark": 67,
            "retake_delay": timedelta(minutes=10),
        },
    )
    if created:
        for order, (text, choices, correct) in enumerate(TEST_QUESTIONS):
            QualificationQuestion.objects.create(
                qualification_type=qtype,
                text=text,
                choices=choices,
                correct_choice=correct,
                order=order,
            )
    return qtype


def load(ctx) -> None:
    build_config, build_payloads = _examples(
        "build",
        {"data_source": "crowd", "instruction_variant": "detailed", "specified": "full"},
        BUILD_PAYLOADS,
    )
    _campaign(
        ctx,
        title="Build a model for the robot",
        kind="build",
        owner={"owner_client": ctx.robot_client},
        description="Build a block model of an object on the robot's 9 x 9 tabletop.",
        instructions="Use one colour per part. The robot learns how people build each object.",
        config=build_config,
        items=[HitItem(payload=p) for p in build_payloads],
    )
    rate_config, rate_payloads = _examples("rate", {}, RATE_PAYLOADS)
    _campaign(
        ctx,
        title="Rate ten houses",
        kind="rate",
        owner={"owner_user": ctx.requester},
        description="How good is each block model of a house? 1 (poor) to 5 (excellent).",
        instructions="Look at each model and rate how well it shows a house.",
        config=rate_config,
        items=[HitItem(payload=p) for p in rate_payloads],
        reward=Decimal("0.15"),
        assignments_per_hit=5,
    )
    qtype = _qualification_test(ctx)
    _campaign(
        ctx,
        title="Name the parts yourself",
        kind="build",
        owner={"owner_user": ctx.requester},
        description="Build an object and name its parts (for workers who passed Grid basics).",
        instructions="Use one colour per part, then type each part's name and a title.",
        config={"data_source": "crowd", "instruction_variant": "concise", "specified": "partial"},
        items=[HitItem(payload=p) for p in PARTIAL_PAYLOADS],
        reward=Decimal("0.20"),
        requirements=[RequirementSpec(comparator="exists", qualification_type=qtype)],
    )
    demo_kinds.load(ctx, house_grid)  # outline, group, grade and a supervisor
