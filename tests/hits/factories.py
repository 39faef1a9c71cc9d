"""Factories for the HIT machinery's tests (the yes/no test kind by default)."""

from __future__ import annotations

from datetime import timedelta
from decimal import Decimal

import factory
from django.utils import timezone

from crowdplatform.accounts.services import requester_group_ensure
from hits.models import HIT, Assignment, Campaign
from tests.factories import UserFactory


def requester_user(username: str):
    user = UserFactory(username=username, is_staff=True)
    user.groups.add(requester_group_ensure())
    return user


class CampaignFactory(factory.django.DjangoModelFactory):
    class Meta:
        model = Campaign

    kind = "yesno"
    title = factory.Sequence(lambda n: f"Campaign {n}")
    description = "Answer a yes/no question."
    instructions = "Read the question and pick yes or no."
    reward = Decimal("0.10")
    assignments_per_hit = 2
    assignment_duration = timedelta(minutes=10)
    lifetime = timedelta(days=7)
    auto_approval_delay = timedelta(days=3)
    status = Campaign.Status.PUBLISHED
    owner_user = factory.SubFactory(UserFactory, is_staff=True)
    config = factory.LazyFunction(lambda: {"strict": False})
    published_at = factory.LazyFunction(timezone.now)
    expires_at = factory.LazyFunction(lambda: timezone.now() + timedelta(days=7))


class HITFactory(factory.django.DjangoModelFactory):
    class Meta:
        model = HIT

    campaign = factory.SubFactory(CampaignFactory)
    payload = factory.Sequence(lambda n: {"question": f"Is {n} even?"})


class AssignmentFactory(factory.django.DjangoModelFactory):
    class Meta:
        model = Assignment

    hit = factory.SubFactory(HITFactory)
    worker = factory.SubFactory(UserFactory)
    status = Assignment.Status.ACCEPTED
    accepted_at = factory.LazyFunction(timezone.now)
    deadline = factory.LazyAttribute(lambda o: o.accepted_at + timedelta(minutes=10))
