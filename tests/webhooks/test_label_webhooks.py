"""Webhooks: signed, retried after failures, one delivery per acceptance, no private hosts."""

from __future__ import annotations

import hashlib
import hmac
import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from unittest import mock

import pytest
import requests
from django.conf import settings as django_settings
from standardwebhooks.webhooks import Webhook

from crowdplatform.core import http
from crowdplatform.labels import events
from crowdplatform.webhooks import services as webhooks
from crowdplatform.webhooks import signing
from crowdplatform.webhooks.models import WebhookDelivery
from crowdplatform.webhooks.tasks import webhook_deliver
from tests.labels.factories import game_session, label_request, record

pytestmark = pytest.mark.django_db


class Receiver:
    """A tiny HTTP server on 127.0.0.1 answering with the given status codes in turn."""

    def __init__(self, statuses: list[int]):
        self.statuses = list(statuses)
        self.requests: list[tuple[dict, bytes]] = []
        receiver = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self):
                body = self.rfile.read(int(self.headers["Content-Length"]))
                receiver.requests.append((dict(self.headers), body))
                code = (
                    receiver.statuses.pop(0) if len(receiver.statuses) > 1 else receiver.statuses[0]
                )
                self.send_response(code)
                self.send_header("Content-Length", "2")
                self.end_headers()
                self.wfile.write(b"ok")

            def log_message(self, *args):
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/hook"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture
def celery_retries():
    """Let eager Celery run its own retries (it re-raises ``Retry`` when propagating)."""
    from crowdplatform.celery import app

    previous = app.conf.task_eager_propagates
    app.conf.task_eager_propagates = False
    yield
    app.conf.task_eager_propagates = previous


def _accept(label, group, callbacks):
    with callbacks(execute=True):
        for _ in range(label.min_matches):
            outcome = record(label, "hard", game_session(group))
    assert outcome.accepted
    return outcome


def test_the_result_is_posted_signed_with_the_clients_secret(
    robot, group, django_capture_on_commit_callbacks
):
    client = robot[0]
    with Receiver([200]) as receiver:
        label = label_request(client, group, min_matches=2, callback_url=receiver.url)
        _accept(label, group, django_capture_on_commit_callbacks)
    assert len(receiver.requests) == 1
    headers, body = receiver.requests[0]
    expected = hmac.new(client.webhook_secret.encode(), body, hashlib.sha256).hexdigest()
    assert headers["X-Crowdplatform-Signature"] == f"sha256={expected}"
    assert signing.legacy_signature_verify(
        client.webhook_secret, body, headers["X-Crowdplatform-Signature"]
    )
    assert not signing.legacy_signature_verify(
        "another-secret", body, headers["X-Crowdplatform-Signature"]
    )
    # Standard Webhooks: the library's own verifier accepts it under the client's secret
    standard = {k.lower(): v for k, v in headers.items()}
    assert Webhook(client.webhook_secret.encode()).verify(body, standard) == json.loads(body)
    with pytest.raises(Exception, match="signature"):
        Webhook(b"another-secret").verify(body, standard)
    assert standard["webhook-id"] == headers["X-Crowdplatform-Delivery"]
    assert headers["X-Crowdplatform-Event"] == "label.accepted"
    assert headers["Content-Type"] == "application/json"
    payload = json.loads(body)
    delivery = WebhookDelivery.objects.get()
    assert (
        payload["delivery_id"] == headers["X-Crowdplatform-Delivery"] == str(delivery.delivery_id)
    )
    result = payload["label"]
    assert (result["id"], result["status"], result["attribute"]) == (label.pk, "accepted", "hard")
    # two players of reliability 0.97 agree: posterior 0.97² / (0.97² + 2 · 0.015²)
    assert result["counts"] == {"hard": 2}
    assert result["confidence"] == pytest.approx(0.97**2 / (0.97**2 + 2 * 0.015**2))
    assert result["wilson_95"][1] == 1.0
    assert delivery.status == "delivered" and delivery.attempts == 1
    assert delivery.last_status_code == 200 and delivery.delivered_at is not None


@pytest.mark.parametrize("celery_does_it", [True, False], ids=["celery-retry", "eager-loop"])
def test_a_failing_receiver_is_retried_until_it_answers(
    robot, group, django_capture_on_commit_callbacks, request, celery_does_it
):
    if celery_does_it:
        request.getfixturevalue("celery_retries")
    with Receiver([500, 503, 200]) as receiver:
        label = label_request(robot[0], group, min_matches=1, callback_url=receiver.url)
        _accept(label, group, django_capture_on_commit_callbacks)
    delivery = WebhookDelivery.objects.get()
    assert delivery.status == "delivered" and delivery.attempts == 3
    bodies = {body for _, body in receiver.requests}
    ids = {h["X-Crowdplatform-Delivery"] for h, _ in receiver.requests}
    assert len(receiver.requests) == 3 and len(bodies) == 1 and len(ids) == 1  # same bytes


def test_network_errors_are_retried_with_backoff_then_the_delivery_fails(
    robot, group, django_capture_on_commit_callbacks, celery_retries
):
    label = label_request(
        robot[0], group, min_matches=1, callback_url="https://robot.example.org/h"
    )
    with mock.patch(
        "crowdplatform.core.http.post", side_effect=requests.ConnectionError("refused")
    ) as post:
        _accept(label, group, django_capture_on_commit_callbacks)
    assert post.call_count == django_settings.WEBHOOK_MAX_RETRIES + 1
    delivery = WebhookDelivery.objects.get()
    assert (
        delivery.status == "failed" and delivery.attempts == django_settings.WEBHOOK_MAX_RETRIES + 1
    )
    assert "refused" in delivery.last_error
    assert webhook_deliver.retry_backoff is True and webhook_deliver.acks_late is True


def test_a_client_error_is_not_retried(robot, group, django_capture_on_commit_callbacks):
    with Receiver([404]) as receiver:
        label = label_request(robot[0], group, min_matches=1, callback_url=receiver.url)
        _accept(label, group, django_capture_on_commit_callbacks)
    delivery = WebhookDelivery.objects.get()
    assert delivery.status == "failed" and delivery.attempts == 1
    assert delivery.last_status_code == 404 and len(receiver.requests) == 1


def test_one_delivery_per_acceptance(robot, group, django_capture_on_commit_callbacks):
    with Receiver([200]) as receiver:
        label = label_request(robot[0], group, min_matches=1, callback_url=receiver.url)
        _accept(label, group, django_capture_on_commit_callbacks)
        delivery = WebhookDelivery.objects.get()
        # the task redelivered (acks_late), or the acceptance hook run again: no new POST
        webhook_deliver.delay(delivery.pk)
        with django_capture_on_commit_callbacks(execute=True):
            assert events.delivery_for_acceptance(label=label).pk == delivery.pk
        assert len(receiver.requests) == 1
    assert WebhookDelivery.objects.count() == 1


def test_no_callback_url_no_delivery(robot, group, django_capture_on_commit_callbacks):
    label = label_request(robot[0], group, min_matches=1)
    _accept(label, group, django_capture_on_commit_callbacks)
    assert WebhookDelivery.objects.count() == 0


def test_retry_sends_a_failed_delivery_again(robot, group, django_capture_on_commit_callbacks):
    with Receiver([404, 200]) as receiver:
        label = label_request(robot[0], group, min_matches=1, callback_url=receiver.url)
        _accept(label, group, django_capture_on_commit_callbacks)
        delivery = WebhookDelivery.objects.get()
        assert delivery.status == "failed"
        with django_capture_on_commit_callbacks(execute=True):
            webhooks.delivery_retry(delivery=delivery)
    delivery.refresh_from_db()
    assert delivery.status == "delivered" and delivery.attempts == 2


def test_private_hosts_are_refused_where_configured(
    robot, robot_api, group, settings, django_capture_on_commit_callbacks
):
    settings.WEBHOOK_ALLOW_PRIVATE_HOSTS = False
    from tests.labels.factories import upload_file

    image_id = robot_api.post(
        "/api/v1/images/", {"file": upload_file()}, format="multipart"
    ).json()["id"]
    for url in ("http://127.0.0.1:8000/hook", "http://10.1.2.3/hook", "http://[::1]/hook"):
        response = robot_api.post(
            "/api/v1/label-requests/",
            {
                "attribute_group": "stiffness",
                "image_id": image_id,
                "bbox": [0, 0, 4, 4],
                "callback_url": url,
            },
            format="json",
        )
        assert response.status_code == 400 and "callback_url" in response.json(), url
    # a label created while private hosts were allowed is checked again before sending
    settings.WEBHOOK_ALLOW_PRIVATE_HOSTS = True
    label = label_request(robot[0], group, min_matches=1, callback_url="http://127.0.0.1:9/x")
    settings.WEBHOOK_ALLOW_PRIVATE_HOSTS = False
    with mock.patch("crowdplatform.core.http.post") as post:
        _accept(label, group, django_capture_on_commit_callbacks)
    post.assert_not_called()
    delivery = WebhookDelivery.objects.get()
    assert delivery.status == "failed" and "public host" in delivery.last_error


def test_production_default_refuses_private_hosts(settings):
    import os
    import subprocess
    import sys

    env = {
        **os.environ,
        "DJANGO_ENV": "production",
        "DJANGO_SECRET_KEY": "x" * 50,
        "REDIS_URL": "redis://127.0.0.1:6379/15",
        "DJANGO_ALLOWED_HOSTS": "example.org",
    }
    env.pop("WEBHOOK_ALLOW_PRIVATE_HOSTS", None)
    code = "import crowdplatform.settings as s; print(s.WEBHOOK_ALLOW_PRIVATE_HOSTS)"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.strip() == "False", out.stderr
    settings.WEBHOOK_ALLOW_PRIVATE_HOSTS = False
    with pytest.raises(events.CallbackUrlRejected):
        events.callback_url_check("http://localhost/hook")
    settings.WEBHOOK_ALLOW_PRIVATE_HOSTS = True
    events.callback_url_check("http://localhost/hook")  # development: allowed


def test_a_name_that_rebinds_to_a_private_address_gets_nothing(
    robot, group, settings, django_capture_on_commit_callbacks
):
    """DNS rebinding: the name looked public when checked, the connection lands on
    loopback. The connected address is checked before anything is sent."""
    with Receiver([204]) as receiver:
        label = label_request(robot[0], group, min_matches=1, callback_url=receiver.url)
        settings.WEBHOOK_ALLOW_PRIVATE_HOSTS = False
        with mock.patch("crowdplatform.core.http.url_check"):  # fooled by the first answer
            _accept(label, group, django_capture_on_commit_callbacks)
    assert receiver.requests == []
    delivery = WebhookDelivery.objects.get()
    assert delivery.status == "failed" and delivery.attempts == 1
    assert "private address (127.0.0.1)" in delivery.last_error


@pytest.mark.parametrize(
    ("peer", "public"),
    [
        (("93.184.216.34", 443), True),
        (("2606:2800:220:1:248:1893:25c8:1946", 443, 0, 0), True),
        (("10.0.0.7", 80), False),
        (("::ffff:192.168.1.1", 80, 0, 0), False),
        (("fe80::1%eth0", 80, 0, 2), False),
        (("169.254.169.254", 80), False),
    ],
)
def test_the_connected_address_must_be_public(peer, public):
    sock = mock.Mock(getpeername=mock.Mock(return_value=peer))
    if public:
        http._peer_check(sock)
    else:
        with pytest.raises(http.PrivatePeerRefused):
            http._peer_check(sock)
