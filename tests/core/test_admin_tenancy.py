"""Tenancy in the admin: a requester sees only their own and their robots' objects.

The test builds the same world twice, for requester A (with robot A) and requester B
(with robot B), then walks every model registered in the admin. For each model A may
open, none of B's rows is in A's list and B's change page is refused; A's own rows are
there (so an admin that showed nothing at all would fail too). Models that are not
tenant-scoped must be ones requesters cannot open at all.
"""

from __future__ import annotations

from datetime import timedelta
from decimal import Decimal

import pytest
from django.contrib import admin
from django.test import Client, RequestFactory
from django.utils import timezone

from crowdplatform.accounts.services import robot_client_create
from crowdplatform.core import tenancy
from crowdplatform.webhooks.models import WebhookDelivery
from hits.models import (
    HIT,
    Assignment,
    Campaign,
    GoldResult,
    LedgerEntry,
    QualificationScore,
    QualificationType,
    WorkerBlock,
)
from tests.factories import UserFactory
from tests.hits.factories import requester_user
from tests.labels.factories import (
    game_session,
    label_request,
    platform_group,
    record,
    stored_image,
)

pytestmark = pytest.mark.django_db


def _world(tag: str, group) -> dict[str, list]:
    """Objects owned by requester ``tag`` and by their robot; returns pks per model label."""
    owner = requester_user(f"req-{tag}")
    client, _ = robot_client_create(name=f"robot-{tag}", owner=owner, verified=True)
    image = stored_image(client)
    from crowdplatform.labels import services as label_services

    own_group = label_services.attribute_group_create(
        owner=client, name=f"group-{tag}", attributes=["left", "right"]
    )
    label = label_request(client, group, min_matches=10)
    record(label, "soft", game_session(group))
    delivery = WebhookDelivery.objects.create(
        client=client,
        event="label.accepted",
        subject=f"label:{label.pk}",
        url="http://x/",
        body="{}",
    )
    worker = UserFactory(username=f"worker-{tag}")
    made = {}
    for owner_fields in ({"owner_client": client}, {"owner_user": owner}):
        campaign = Campaign.objects.create(
            kind="rate",
            title=f"{tag} {list(owner_fields)[0]}",
            reward=Decimal("0.10"),
            assignments_per_hit=1,
            assignment_duration=timedelta(minutes=5),
            lifetime=timedelta(days=1),
            auto_approval_delay=timedelta(days=1),
            **owner_fields,
        )
        hit = HIT.objects.create(campaign=campaign, payload={"class_name": "x", "models": []})
        assignment = Assignment.objects.create(
            hit=hit,
            worker=worker,
            status=Assignment.Status.ACCEPTED,
            accepted_at=timezone.now(),
            deadline=timezone.now() + timedelta(minutes=5),
        )
        GoldResult.objects.create(
            assignment=assignment, worker=worker, campaign=campaign, correct=True
        )
        LedgerEntry.objects.create(
            worker=worker,
            amount=Decimal("0.10"),
            kind="reward",
            assignment=assignment,
            campaign=campaign,
        )
        made = {"campaign": campaign}
    qualification = QualificationType.objects.create(name=f"qual-{tag}", owner_user=owner)
    QualificationScore.objects.create(
        qualification_type=qualification, worker=worker, score=1, taken_at=timezone.now()
    )
    WorkerBlock.objects.create(requester_user=owner, worker=worker, reason="spam")
    from robots.jobs.services import job_create

    job_create(client=client, kind="build_model", key=f"job-{tag}", payload={"tag": tag})
    from robots.learning.models import DifficultyModel, ImitationRequest

    ImitationRequest.objects.create(
        owner=owner,
        client=client,
        grid=[1] + [0] * 80,
        class_name=tag,
        part_names=["a", "", "", ""],
    )
    DifficultyModel.objects.create(client=client, n_builds=8, failure_rate=0.5, parameters={})
    del made, image, own_group, delivery
    return {"owner": owner, "client": client}


@pytest.fixture
def worlds():
    group = platform_group()
    a = _world("a", group)
    b = _world("b", group)
    return a, b


def _visible(model_admin, user):
    request = RequestFactory().get("/admin/")
    request.user = user
    return model_admin.get_queryset(request)


def test_a_requester_sees_only_their_own_robots_objects_in_every_admin(worlds):
    (a, b) = worlds
    browser = Client()
    browser.force_login(a["owner"])
    checked = 0
    for model, model_admin in admin.site._registry.items():
        label = model._meta.label_lower
        request = RequestFactory().get("/admin/")
        request.user = a["owner"]
        if not isinstance(model_admin, tenancy.TenantAdminMixin):
            assert not model_admin.has_module_permission(
                request
            ) or not model_admin.has_view_permission(request), (
                f"{label} is shown to requesters without a tenancy rule"
            )
            continue
        rule = tenancy.rule_of(model)
        everything = model._default_manager.all()
        mine = everything.filter(
            tenancy.user_q(a["owner"], model, owned_only=True) or tenancy.Q(pk__in=[])
        )
        theirs = everything.filter(
            tenancy.user_q(b["owner"], model, owned_only=True) or tenancy.Q(pk__in=[])
        )
        if rule in (tenancy.PLATFORM,):
            assert (
                browser.get(f"/admin/{model._meta.app_label}/{model._meta.model_name}/").status_code
                == 403
            )
            continue
        if rule == tenancy.SHARED or not model_admin.has_view_permission(request):
            continue
        shown = set(_visible(model_admin, a["owner"]).values_list("pk", flat=True))
        assert set(theirs.values_list("pk", flat=True)).isdisjoint(shown), label
        assert set(mine.values_list("pk", flat=True)) <= shown, label
        for pk in theirs.values_list("pk", flat=True)[:2]:
            page = browser.get(
                f"/admin/{model._meta.app_label}/{model._meta.model_name}/{pk}/change/"
            )
            assert page.status_code in (302, 404), f"{label} {pk}: {page.status_code}"
        if theirs.exists():
            checked += 1
    assert checked >= 12  # the world reached most owned models


def test_every_tenant_scoped_admin_model_has_a_rule():
    for model, model_admin in admin.site._registry.items():
        if isinstance(model_admin, tenancy.TenantAdminMixin):
            tenancy.rule_of(model)  # raises NoTenancyRule


def test_foreign_key_choices_are_scoped_too(worlds):
    (a, b) = worlds
    browser = Client()
    browser.force_login(a["owner"])
    page = browser.get("/admin/hits/qualificationscore/add/").content.decode()
    assert "qual-a" in page and "qual-b" not in page


def test_the_webhook_secret_is_not_shown_and_rotates_once(worlds):
    (a, _) = worlds
    client = a["client"]
    browser = Client()
    browser.force_login(a["owner"])
    old = client.webhook_secret
    page = browser.get(f"/admin/accounts/robotclient/{client.pk}/change/").content.decode()
    assert old not in page
    response = browser.post(
        "/admin/accounts/robotclient/",
        {"action": "rotate_webhook_secret", "_selected_action": [client.pk]},
        follow=True,
    )
    client.refresh_from_db()
    assert client.webhook_secret != old and client.webhook_secret in response.content.decode()
    again = browser.get(f"/admin/accounts/robotclient/{client.pk}/change/").content.decode()
    assert client.webhook_secret not in again


def test_platform_groups_are_visible_to_requesters_but_read_only(worlds):
    from crowdplatform.labels.models import AttributeGroup

    (a, _) = worlds
    platform = AttributeGroup.objects.get(owner__isnull=True)
    browser = Client()
    browser.force_login(a["owner"])
    listing = browser.get("/admin/labels/attributegroup/").content.decode()
    assert platform.name in listing and "group-a" in listing and "group-b" not in listing
    page = browser.get(f"/admin/labels/attributegroup/{platform.pk}/change/")
    assert page.status_code == 200 and 'name="_save"' not in page.content.decode()
    post = browser.post(f"/admin/labels/attributegroup/{platform.pk}/change/", {"name": "hijacked"})
    platform.refresh_from_db()
    assert post.status_code == 403 and platform.name != "hijacked"
