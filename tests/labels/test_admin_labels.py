"""The platform admin's workplace for labels: lists, thumbnails, bars, history, retry, uploads."""

from __future__ import annotations

from decimal import Decimal
from unittest import mock

import pytest
from django.test import Client

from crowdplatform.labels.models import Label
from crowdplatform.media.models import Image
from crowdplatform.webhooks.models import WebhookDelivery
from tests.factories import PASSWORD
from tests.labels.factories import (
    game_session,
    ground_truth,
    label_request,
    png_bytes,
    record,
    stored_image,
    upload_file,
)

pytestmark = pytest.mark.django_db


@pytest.fixture
def requester_browser():
    """A platform admin: platform ground truth and groups are theirs (requesters see only
    their own robots' labels, tested in tests/core/test_admin_tenancy.py)."""
    from django.contrib.auth import get_user_model

    user = get_user_model().objects.create_superuser("rita", "", PASSWORD)
    browser = Client()
    browser.force_login(user)
    return browser


def test_label_list_filters_and_confidence_bar(requester_browser, robot, share_group):
    group = share_group  # the share rule: confidence = 3 of 4 matches
    label = label_request(robot[0], group, min_matches=10)
    for attribute in ["soft"] * 3 + ["hard"]:
        record(label, attribute, game_session(group))
    ground_truth(group, "hard")
    page = requester_browser.get("/admin/labels/label/")
    assert page.status_code == 200
    html = page.content.decode()
    assert "width:75.0%" in html  # 3 of 4 matches
    assert "4 / 10" in html
    assert "<img" in html
    filtered = requester_browser.get("/admin/labels/label/?status__exact=ground_truth")
    assert filtered.status_code == 200
    assert filtered.context["cl"].result_count == 1
    by_owner = requester_browser.get(f"/admin/labels/label/?owner__id__exact={robot[0].pk}")
    assert by_owner.context["cl"].result_count == 1
    by_group = requester_browser.get(f"/admin/labels/label/?group__id__exact={group.pk}")
    assert by_group.context["cl"].result_count == 2


def test_label_page_shows_the_match_history(requester_browser, robot, group):
    label = label_request(robot[0], group)
    session = game_session(group)
    record(label, "medium", session, key="chain-12")
    page = requester_browser.get(f"/admin/labels/label/{label.pk}/change/")
    assert page.status_code == 200
    html = page.content.decode()
    assert "match history" in html.lower() and "chain-12" in html
    assert "matches per attribute" in html.lower()


def test_withdraw_action(requester_browser, robot, group):
    label = label_request(robot[0], group)
    response = requester_browser.post(
        "/admin/labels/label/", {"action": "withdraw", "_selected_action": [label.pk]}
    )
    assert response.status_code == 302
    label.refresh_from_db()
    assert label.status == "withdrawn"


def test_add_platform_ground_truth_in_the_admin(requester_browser, group):
    image = stored_image(None, 40, 40)
    hard = group.attributes.get(name="hard")
    bad = requester_browser.post(
        "/admin/labels/label/add/",
        {
            "group": group.pk,
            "attribute": hard.pk,
            "image": image.pk,
            "bbox_x": 0,
            "bbox_y": 0,
            "bbox_w": 41,
            "bbox_h": 10,
        },
    )
    assert bad.status_code == 200 and "not inside" in bad.content.decode()
    assert Label.objects.count() == 0
    ok = requester_browser.post(
        "/admin/labels/label/add/",
        {
            "group": group.pk,
            "attribute": hard.pk,
            "image": image.pk,
            "bbox_x": 0,
            "bbox_y": 0,
            "bbox_w": 40,
            "bbox_h": 40,
        },
    )
    assert ok.status_code == 302, ok.content.decode()[:2000]
    label = Label.objects.get()
    assert (label.status, label.attribute, label.owner) == ("ground_truth", hard, None)


def test_upload_an_image_in_the_admin_is_verified(requester_browser):
    fake = requester_browser.post(
        "/admin/media/image/add/", {"upload": upload_file(b"nope", name="x.png")}
    )
    assert fake.status_code == 200 and Image.objects.count() == 0
    data = png_bytes(30, 20)
    ok = requester_browser.post("/admin/media/image/add/", {"upload": upload_file(data)})
    assert ok.status_code == 302
    image = Image.objects.get()
    assert (image.width, image.height) == (30, 20)
    listing = requester_browser.get("/admin/media/image/").content.decode()
    assert image.file.url in listing and "30×20" in listing


def test_group_admin_shows_attributes_and_counts(requester_browser, robot, group):
    ground_truth(group, "soft")
    label_request(robot[0], group)
    listing = requester_browser.get("/admin/labels/attributegroup/")
    assert listing.status_code == 200
    row = listing.context["cl"].result_list[0]
    assert (row.n_attributes, row.n_truth, row.n_open) == (3, 1, 1)
    page = requester_browser.get(f"/admin/labels/attributegroup/{group.pk}/change/")
    assert "supercategory" in page.content.decode()


def test_retry_action_sends_a_failed_delivery_again(
    requester_browser, robot, group, django_capture_on_commit_callbacks
):
    # one trusted player (reliability 0.9): posterior 0.9
    label = label_request(
        robot[0],
        group,
        min_matches=1,
        accept_confidence=Decimal("0.8"),
        callback_url="https://r.example.org/h",
    )
    failing = mock.Mock(status_code=410, text="gone")
    with (
        mock.patch("crowdplatform.core.http.post", return_value=failing),
        django_capture_on_commit_callbacks(execute=True),
    ):
        record(label, "soft", game_session(group))
    delivery = WebhookDelivery.objects.get()
    assert delivery.status == "failed"
    listing = requester_browser.get("/admin/webhooks/webhookdelivery/?status__exact=failed")
    assert listing.context["cl"].result_count == 1
    ok = mock.Mock(status_code=204, text="")
    with (
        mock.patch("crowdplatform.core.http.post", return_value=ok) as post,
        django_capture_on_commit_callbacks(execute=True),
    ):
        response = requester_browser.post(
            "/admin/webhooks/webhookdelivery/",
            {"action": "retry", "_selected_action": [delivery.pk]},
        )
    assert response.status_code == 302 and post.call_count == 1
    delivery.refresh_from_db()
    assert delivery.status == "delivered" and delivery.attempts == 2


def test_workers_cannot_open_the_admin(worker_client):
    assert worker_client.get("/admin/labels/label/").status_code == 302


def test_requests_cannot_be_deleted_only_withdrawn(requester_browser, robot, group):
    request_label = label_request(robot[0], group)
    truth = ground_truth(group, "soft")
    assert (
        requester_browser.get(f"/admin/labels/label/{request_label.pk}/delete/").status_code == 403
    )
    page = requester_browser.get(f"/admin/labels/label/{truth.pk}/delete/")
    assert page.status_code == 200
    assert (
        requester_browser.post(
            f"/admin/labels/label/{truth.pk}/delete/", {"post": "yes"}
        ).status_code
        == 302
    )
    assert not Label.objects.filter(pk=truth.pk).exists()
    assert Label.objects.filter(pk=request_label.pk).exists()
