"""A delivery's POST holds no transaction and no row lock: while the receiver is slow,
other writers update the delivery's label (and the delivery row itself) at once."""

from __future__ import annotations

import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest
from django.conf import settings as django_settings
from django.db import connection, connections

from crowdplatform.labels.models import Label
from crowdplatform.webhooks import services
from crowdplatform.webhooks.models import WebhookDelivery


@pytest.fixture
def slow_receiver():
    inside = threading.Event()
    release = threading.Event()

    class Handler(BaseHTTPRequestHandler):
        def do_POST(self):
            self.rfile.read(int(self.headers["Content-Length"]))
            inside.set()
            release.wait(20)
            self.send_response(200)
            self.send_header("Content-Length", "0")
            self.end_headers()

        def log_message(self, *args):
            pass

    server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}/hook", inside, release
    release.set()
    server.shutdown()
    server.server_close()


@pytest.mark.django_db(transaction=True)
def test_other_transactions_update_the_label_while_the_post_waits(robot, slow_receiver):
    from tests.labels.factories import label_request, platform_group

    url, inside, release = slow_receiver
    label = label_request(robot[0], platform_group(), min_matches=3, callback_url=url)
    delivery = WebhookDelivery.objects.create(
        client=robot[0], event="label.accepted", subject=f"label:{label.pk}", url=url, body="{}"
    )
    outcome: dict[str, str] = {}

    def deliver():
        try:
            outcome["status"] = services.delivery_attempt(delivery_id=delivery.pk)
        finally:
            connections.close_all()

    worker = threading.Thread(target=deliver)
    worker.start()
    assert inside.wait(10), "the receiver was never called"
    # The POST is in flight. Another connection writes both rows, with a short lock timeout
    # on PostgreSQL so a held lock would fail the test instead of hanging it.
    if connection.vendor == "postgresql":
        with connection.cursor() as cursor:
            cursor.execute("SET lock_timeout = '2s'")
    assert Label.objects.filter(pk=label.pk).update(confidence=0.5) == 1
    assert WebhookDelivery.objects.filter(pk=delivery.pk).update(last_error="meanwhile") == 1
    # and the attempt is already counted, before the POST returns (a killed worker's
    # attempt is not lost)
    assert WebhookDelivery.objects.get(pk=delivery.pk).attempts == 1
    release.set()
    worker.join(20)
    assert outcome["status"] == "delivered"
    delivery.refresh_from_db()
    assert delivery.status == "delivered" and delivery.claimed_until is None


@pytest.mark.django_db
def test_a_leased_delivery_is_not_posted_twice(robot):
    from django.utils import timezone

    delivery = WebhookDelivery.objects.create(
        client=robot[0],
        event="label.accepted",
        subject="label:1",
        url="http://127.0.0.1:9/",
        body="{}",
    )
    WebhookDelivery.objects.filter(pk=delivery.pk).update(
        claimed_until=timezone.now() + timezone.timedelta(minutes=1)
    )
    assert services.delivery_attempt(delivery_id=delivery.pk) == "pending"
    assert WebhookDelivery.objects.get(pk=delivery.pk).attempts == 0


@pytest.mark.django_db
def test_the_sweeper_enqueues_pending_deliveries_whose_enqueue_was_lost(robot, monkeypatch):
    from datetime import timedelta

    from django.utils import timezone

    old = WebhookDelivery.objects.create(
        client=robot[0], event="label.accepted", subject="label:1", url="http://x/", body="{}"
    )
    WebhookDelivery.objects.filter(pk=old.pk).update(
        created_at=timezone.now() - timedelta(minutes=5)
    )
    fresh = WebhookDelivery.objects.create(
        client=robot[0], event="label.accepted", subject="label:2", url="http://x/", body="{}"
    )
    sent: list[int] = []

    class Fake:
        def delay(self, pk):
            sent.append(pk)

    monkeypatch.setattr(services, "_deliver_task", lambda: Fake())
    assert services.deliveries_sweep() == 1
    assert sent == [old.pk] and fresh.pk not in sent


def test_the_sdk_verifies_what_the_platform_signs():
    import json
    from datetime import UTC, datetime

    from crowdplatform.webhooks.signing import headers_for
    from robots.client import WebhookVerificationError, verify_webhook

    body = json.dumps({"event": "label.accepted", "delivery_id": "d-1"}).encode()
    now = datetime(2026, 12, 15, 12, 0, tzinfo=UTC)
    headers = headers_for(
        secret="s3cret", delivery_id="d-1", event="label.accepted", body=body, now=now
    )
    assert verify_webhook("s3cret", body, headers, now=now.timestamp())["delivery_id"] == "d-1"
    for bad_secret, bad_body, at in (
        ("other", body, now.timestamp()),
        ("s3cret", body + b" ", now.timestamp()),
        ("s3cret", body, now.timestamp() + 3600),  # replayed an hour later
    ):
        with pytest.raises(WebhookVerificationError):
            verify_webhook(bad_secret, bad_body, headers, now=at)


@pytest.mark.django_db
def test_a_lease_is_taken_back_by_its_own_task_only(robot):
    """The task whose outcome could not be recorded (a database error after the POST)
    retries under the same Celery id and takes its lease back at once; any other task
    waits for the lease to run out. Every claim counts an attempt before the POST."""
    delivery = WebhookDelivery.objects.create(
        client=robot[0], event="label.accepted", subject="label:9", url="http://x/", body="{}"
    )
    assert services._claim(delivery.pk, "task-a") is not None
    assert services._claim(delivery.pk, "task-b") is None
    assert services._claim(delivery.pk, "") is None
    again = services._claim(delivery.pk, "task-a")
    assert again is not None and again.attempts == 2 and again.claim_token == "task-a"
    lease = (again.claimed_until - again.last_attempt_at).total_seconds()
    assert lease == pytest.approx(
        float(django_settings.WEBHOOK_TIMEOUT) + services.LEASE_MARGIN_SECONDS
    )
