"""Webhook deliveries survive a killed worker, an unreachable broker and a database error
inside the task: each is delivered, within the sweep period, at most twice (issue 9).

The deliveries are created as the platform creates them (``delivery_create`` inside the
transaction of the change, enqueued at commit) in this process; a real
``celery -A crowdplatform worker -B`` subprocess (prefork pool and the beat that runs the
sweeper every ``SWEEP_SECONDS``) delivers them to a receiver thread of this process.
"""

from __future__ import annotations

import time

import pytest
from django.db import transaction

from crowdplatform.webhooks.models import WebhookDelivery
from crowdplatform.webhooks.services import LEASE_MARGIN_SECONDS, delivery_create
from tests.factories import RobotClientFactory
from tests.faults.stack import (
    SWEEP_SECONDS,
    WEBHOOK_TIMEOUT,
    backend_pid,
    terminate_backends,
    wait_for,
)

pytestmark = pytest.mark.django_db(transaction=True)


LEASE = WEBHOOK_TIMEOUT + LEASE_MARGIN_SECONDS
#: A delivery waits at most this long after it is due: one sweep to notice it is
#: old enough, one more to run, and a worker's time to take the task.
SWEEP_BOUND = 3 * SWEEP_SECONDS + 5


def _create(url: str, n: int, tag: str) -> list[WebhookDelivery]:
    client = RobotClientFactory(name=f"robot-{tag}")
    with transaction.atomic():
        return [
            delivery_create(
                client=client,
                event="label.accepted",
                subject=f"{tag}:{i}",
                url=url,
                data={"label": i},
            )
            for i in range(n)
        ]


def _statuses(deliveries: list[WebhookDelivery]) -> dict[str, int]:
    rows = WebhookDelivery.objects.filter(pk__in=[d.pk for d in deliveries])
    out: dict[str, int] = {}
    for status in rows.values_list("status", flat=True):
        out[status] = out.get(status, 0) + 1
    return out


def _all_delivered(deliveries: list[WebhookDelivery]):
    return lambda: _statuses(deliveries) == {"delivered": len(deliveries)}


def _assert_each_received_once_or_twice(receiver, deliveries: list[WebhookDelivery]) -> None:
    received = receiver.snapshot()
    ids = {str(d.delivery_id) for d in deliveries}
    assert set(received) == ids, "every delivery reached the receiver, and nothing else did"
    assert max(received.values()) <= 2, received
    # the attempt is counted before the POST: no POST the database does not know of
    for row in WebhookDelivery.objects.filter(pk__in=[d.pk for d in deliveries]):
        assert row.attempts >= received[str(row.delivery_id)], (row.attempts, row.delivery_id)


def test_a_killed_worker_loses_no_delivery(new_worker, receiver):
    receiver.delay = 0.6  # slow enough that the kill cuts POSTs off mid-way
    worker = new_worker()
    deliveries = _create(receiver.url, 10, "kill")
    assert wait_for(lambda: receiver.count() >= 3, timeout=20) is not None, worker.tail()
    worker.kill()  # SIGKILL: the POSTs in flight and the prefetched tasks are never acked
    killed_at = time.monotonic()
    unfinished = len(deliveries) - _statuses(deliveries).get("delivered", 0)
    assert unfinished >= 3, "the kill left work in flight (else this test proves nothing)"

    new_worker()
    waited = wait_for(_all_delivered(deliveries), timeout=LEASE + SWEEP_BOUND + 10)
    assert waited is not None, _statuses(deliveries)
    # the kill's leases run out after LEASE, the sweeper sends them again within a period
    assert time.monotonic() - killed_at <= LEASE + SWEEP_BOUND
    _assert_each_received_once_or_twice(receiver, deliveries)


def test_an_enqueue_lost_while_the_broker_is_down_is_delivered_after_it_returns(
    new_worker, receiver, broker
):
    new_worker()
    broker.stop()  # the commit's enqueue fails (and is swallowed, the row is the outbox)
    deliveries = _create(receiver.url, 4, "broker")
    assert _statuses(deliveries) == {"pending": 4}
    time.sleep(SWEEP_SECONDS)
    assert receiver.count() == 0

    broker.start()  # same address, empty: the lost enqueues are not in it
    waited = wait_for(_all_delivered(deliveries), timeout=SWEEP_BOUND + 20)
    assert waited is not None, _statuses(deliveries)
    _assert_each_received_once_or_twice(receiver, deliveries)


def test_a_database_error_inside_the_task_is_retried_and_delivered(new_worker, receiver):
    terminated: list[int] = []
    ours = backend_pid()

    def terminate_on_first_post(delivery_id: str, n: int) -> None:
        if n == 1:  # the worker waits for this answer; its next query finds no backend
            terminated.append(terminate_backends(spare=ours))

    receiver.on_post = terminate_on_first_post
    new_worker()
    deliveries = _create(receiver.url, 1, "dberror")
    waited = wait_for(_all_delivered(deliveries), timeout=LEASE + SWEEP_BOUND)
    assert waited is not None, _statuses(deliveries)
    assert terminated and terminated[0] >= 1, "the worker's connection was terminated"
    row = WebhookDelivery.objects.get(pk=deliveries[0].pk)
    # recording the first outcome failed; the task's retry took its own lease back and sent
    # it again, well before the lease would have run out for the sweeper
    assert row.attempts == 2
    assert receiver.snapshot()[str(row.delivery_id)] == 2
    assert waited < LEASE
    _assert_each_received_once_or_twice(receiver, deliveries)
