"""Factories for the build and rate kinds' dataset tests: campaigns, HITs, assignments."""

from __future__ import annotations

from datetime import timedelta

import factory
from django.utils import timezone

from hits.models import HIT, Assignment, Campaign
from tests.factories import UserFactory

BUILD_CONFIG = {"data_source": "crowd", "instruction_variant": "concise", "specified": "full"}


def cells_with(**blocks: list[int]) -> list[int]:
    """81 cells with the given indices set per colour: cells_with(red=[0, 1], blue=[9])."""
    codes = {"red": 1, "yellow": 2, "green": 3, "blue": 4}
    cells = [0] * 81
    for colour, indices in blocks.items():
        for i in indices:
            cells[i] = codes[colour]
    return cells


class CampaignFactory(factory.django.DjangoModelFactory):
    class Meta:
        model = Campaign

    kind = "build"
    title = factory.Sequence(lambda n: f"campaign {n}")
    reward = "0.10"
    assignments_per_hit = 3
    assignment_duration = timedelta(minutes=30)
    lifetime = timedelta(days=7)
    auto_approval_delay = timedelta(days=3)
    status = "published"
    owner_user = factory.SubFactory(UserFactory, password=None)  # no hashing: fast
    config = factory.LazyFunction(lambda: dict(BUILD_CONFIG))


class HITFactory(factory.django.DjangoModelFactory):
    class Meta:
        model = HIT

    campaign = factory.SubFactory(CampaignFactory)
    payload = factory.LazyFunction(
        lambda: {"class_name": "house", "part_names": ["roof", "wall", "", "door"]}
    )


class AssignmentFactory(factory.django.DjangoModelFactory):
    """A reviewed assignment (approved unless told otherwise) with an answer."""

    class Meta:
        model = Assignment

    hit = factory.SubFactory(HITFactory)
    worker = factory.SubFactory(UserFactory, password=None)
    status = "approved"
    answer = factory.LazyFunction(
        lambda: {
            "cells": cells_with(red=[3, 4, 5]),
            "title": "",
            "part_names": ["roof", "", "", ""],
        }
    )
    accepted_at = factory.LazyFunction(lambda: timezone.now() - timedelta(minutes=20))
    deadline = factory.LazyFunction(lambda: timezone.now() + timedelta(minutes=10))
    submitted_at = factory.LazyFunction(lambda: timezone.now() - timedelta(minutes=5))
    reviewed_at = factory.LazyFunction(timezone.now)


def rate_hit(models: dict[str, list[int]], *, campaign=None, class_name: str = "house") -> HIT:
    """A rate HIT over the given {model_id: cells}."""
    campaign = campaign or CampaignFactory(kind="rate", config={})
    payload = {
        "class_name": class_name,
        "models": [{"id": key, "grid": cells} for key, cells in models.items()],
    }
    return HITFactory(campaign=campaign, payload=payload)
