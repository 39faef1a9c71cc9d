"""Races on PostgreSQL: two supervisors deciding one item at once record one decision; two
pipeline steps at once post one group campaign (the rows are locked)."""

from __future__ import annotations

import threading

import pytest
from django.db import close_old_connections, connection

from crowdplatform.core.errors import ApplicationError
from hits.models import HIT, Adjudication, Campaign, Pipeline
from hits.services import assignment_accept, assignment_approve, assignment_submit
from hits.services.grading import grading_campaign_create
from hits.services.pipelines import pipeline_advance, pipeline_create
from hits.services.supervision import adjudication_decide, supervisor_grant
from tests.factories import UserFactory
from tests.hits.factories import requester_user
from tests.hits.test_kinds_rest_pipeline import picture, two_cups

pytestmark = pytest.mark.django_db(transaction=True)


def _race(n: int, work) -> list[str]:
    barrier = threading.Barrier(n)
    outcomes: list[str] = []
    lock = threading.Lock()

    def run(i):
        try:
            barrier.wait()
            try:
                result = str(work(i))
            except ApplicationError as exc:
                result = exc.code
            with lock:
                outcomes.append(result)
        finally:
            close_old_connections()
            connection.close()

    threads = [threading.Thread(target=run, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return sorted(outcomes)


@pytest.fixture(autouse=True)
def _postgres_only():
    if connection.vendor != "postgresql":
        pytest.skip("needs PostgreSQL: SQLite has no row locks (run with DATABASE_URL)")


def test_two_supervisors_at_once_record_one_decision():
    owner = requester_user("owner")
    items = [{"id": f"m{i}", "kind": "image", "url": f"/media/m{i}.png"} for i in range(4)]
    campaign = grading_campaign_create(
        owner_user=owner, items=items, repeats=1, seed=0, assignments_per_hit=2, publish=True
    )
    hit = HIT.objects.get(campaign=campaign)
    for grades in ({"m0": 9, "m1": 2, "m2": 5, "m3": 7}, {"m0": 1, "m1": 10, "m2": 5, "m3": 7}):
        a = assignment_accept(hit=hit, worker=UserFactory(password=None))
        assignment_submit(assignment=a, answer={"grades": grades})
    sups = [UserFactory() for _ in range(2)]
    for sup in sups:
        supervisor_grant(worker=sup, requester_user=owner)

    def decide(i):
        adjudication_decide(
            supervisor=sups[i], hit=hit, decision="reject_all", reason=f"supervisor {i}"
        )
        return "ok"

    assert _race(2, decide) == ["decided", "ok"]  # the second is refused: already decided
    assert Adjudication.objects.filter(hit=hit).count() == 1


def test_two_pipeline_steps_at_once_post_one_group_campaign(monkeypatch):
    from crowdplatform.media.services import image_store
    from tests.factories import RobotClientFactory

    robot = RobotClientFactory()
    image, _ = image_store(upload=picture(), client=robot)
    pipeline = pipeline_create(
        owner_client=robot, image_ids=[image.pk], outline={"assignments_per_hit": 1}
    )
    hit = HIT.objects.get(campaign=pipeline.outline_campaign)
    # no step after the review's commit: the three racers below are the only ones
    monkeypatch.setattr("hits.services.assignments.pipeline_nudge", lambda **kw: None)
    a = assignment_accept(hit=hit, worker=UserFactory(password=None))
    assignment_approve(assignment=assignment_submit(assignment=a, answer=two_cups()))
    outcomes = _race(3, lambda i: pipeline_advance(pipeline_id=pipeline.pk))
    assert outcomes == ["grouping", "waiting", "waiting"]
    assert Campaign.objects.filter(kind="group").count() == 1
    assert Pipeline.objects.get(pk=pipeline.pk).stage == "group"
