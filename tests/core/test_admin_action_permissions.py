"""Admin actions that change something need a permission, not just access to the list.

Django offers an action without ``allowed_permissions`` to everyone who may *view* the
list; a staff member with view rights only could otherwise publish campaigns, approve
work, pay bonuses or issue robot tokens. The registry is walked, so a new action without
a permission fails here.
"""

from __future__ import annotations

import pytest
from django.contrib import admin
from django.contrib.auth.models import Permission
from django.test import Client, RequestFactory

from tests.factories import UserFactory

pytestmark = pytest.mark.django_db

READ_ONLY_PREFIXES = ("export_",)


def _admin_request(user):
    request = RequestFactory().get("/admin/")
    request.user = user
    return request


def _all_actions():
    superuser = UserFactory(username="root", is_staff=True, is_superuser=True)
    request = _admin_request(superuser)
    for model, model_admin in admin.site._registry.items():
        for name, (func, _, _) in model_admin.get_actions(request).items():
            yield model, model_admin, name, func


def test_every_admin_action_that_writes_needs_a_permission():
    missing = [
        f"{model._meta.label}.{name}"
        for model, _, name, func in _all_actions()
        if not name.startswith(READ_ONLY_PREFIXES) and not getattr(func, "allowed_permissions", ())
    ]
    assert missing == []


def _staff_with(*codenames: str):
    user = UserFactory(username="viewer", is_staff=True)
    app_models = [c.split(".") for c in codenames]
    for app_label, codename in app_models:
        user.user_permissions.add(
            Permission.objects.get(content_type__app_label=app_label, codename=codename)
        )
    return type(user).objects.get(pk=user.pk)  # fresh permission cache


def test_view_only_staff_get_the_exports_and_none_of_the_writes():
    viewer = _staff_with(
        "hits.view_campaign",
        "hits.view_assignment",
        "labels.view_label",
        "webhooks.view_webhookdelivery",
        "accounts.view_robotclient",
        "accounts.view_robottoken",
    )
    request = _admin_request(viewer)
    offered = {}
    for model, model_admin in admin.site._registry.items():
        if model_admin.has_view_permission(request):
            offered[model._meta.label] = set(model_admin.get_actions(request))
    assert offered["hits.Campaign"] == {
        "export_results_csv",
        "export_results_json",
        "export_demonstrations_csv",
        "export_demonstrations_json",
        "export_coco",
    }
    assert offered["hits.Assignment"] == {"export_selected_csv", "export_selected_json"}
    for label in ("labels.Label", "webhooks.WebhookDelivery", "accounts.RobotClient"):
        assert offered[label] == set(), label


def test_a_view_only_staff_member_cannot_issue_a_token_by_posting_the_action(robot):
    from crowdplatform.accounts.models import RobotToken

    viewer = _staff_with("accounts.view_robotclient")
    browser = Client()
    browser.force_login(viewer)
    before = RobotToken.objects.count()
    response = browser.post(
        "/admin/accounts/robotclient/",
        {"action": "issue_token", "_selected_action": [robot[0].pk], "index": 0},
        follow=True,
    )
    assert response.status_code == 200
    assert RobotToken.objects.count() == before
    assert "New token" not in response.content.decode()
