"""factory_boy factories shared by the test suites (one section per app)."""

from __future__ import annotations

import factory
from django.contrib.auth import get_user_model

from crowdplatform.accounts.models import RobotClient, WorkerProfile
from crowdplatform.accounts.services import robot_token_issue

PASSWORD = "a-Strong-test-pass-9"


class UserFactory(factory.django.DjangoModelFactory):
    class Meta:
        model = get_user_model()
        django_get_or_create = ("username",)
        skip_postgeneration_save = True

    username = factory.Sequence(lambda n: f"user{n}")
    email = factory.LazyAttribute(lambda o: f"{o.username}@example.org")
    password = factory.PostGenerationMethodCall("set_password", PASSWORD)

    @factory.post_generation
    def with_profile(self, create, extracted, **kwargs):
        if create:
            self.save()
            WorkerProfile.objects.get_or_create(user=self)


class RobotClientFactory(factory.django.DjangoModelFactory):
    class Meta:
        model = RobotClient

    name = factory.Sequence(lambda n: f"robot{n}")
    owner = factory.SubFactory(UserFactory)
    verified = False


def robot_with_token(**kwargs) -> tuple[RobotClient, str]:
    client = RobotClientFactory(**kwargs)
    return client, robot_token_issue(client=client)
