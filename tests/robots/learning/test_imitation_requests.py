"""An imitation request through its seven steps with the services (seed 000 §V-A): the
robot's campaign, approvals, rate HITs, training, inference, candidates, the user's pick
and the platform's simulated arm building it."""

from __future__ import annotations

import pytest

from crowdplatform.core.errors import InvalidInput
from hits.models import Assignment, Campaign
from robots.jobs.models import RobotJob
from robots.learning import selectors
from robots.learning.imitation_requests import (
    ImitationRequestConflict,
    imitation_request_advance,
    imitation_request_choose,
    imitation_request_create,
)
from robots.learning.models import GoalModelVersion, ImitationRequest
from tests.factories import RobotClientFactory, UserFactory
from tests.robots.factories import TREE, answer_build_hits, answer_rate_hits, grid_from_rows

pytestmark = pytest.mark.django_db(transaction=True)

TREE_PARTS = ["fruit", "trunk", "leaves", ""]


@pytest.fixture
def owner():
    return UserFactory(username="uma")


@pytest.fixture
def robot_of(owner):
    return RobotClientFactory(name="gambit", owner=owner)


def _request(owner, robot, **kw):
    return imitation_request_create(
        owner=owner,
        client=robot,
        grid=list(grid_from_rows(list(TREE))),
        class_name="Tree",
        part_names=TREE_PARTS,
        demos_per_class=kw.pop("demos_per_class", 4),
        distractors=kw.pop("distractors", 2),
        raters_per_hit=kw.pop("raters_per_hit", 1),
        **kw,
    )


def test_the_robot_posts_a_fully_specified_campaign_of_the_users_class_and_distractors(
    owner, robot_of
):
    request = _request(owner, robot_of)
    campaign = request.build_campaign
    assert campaign.owner_client == robot_of and campaign.status == Campaign.Status.PUBLISHED
    assert campaign.config["specified"] == "full"
    payloads = [h.payload for h in campaign.hits.order_by("id")]
    assert [p["class_name"] for p in payloads].count("tree") == 0  # kept as typed
    assert {p["class_name"] for p in payloads} == {"Tree", "car", "person"}
    assert payloads[0]["part_names"] == TREE_PARTS and len(payloads) == 12
    assert request.status == ImitationRequest.Status.COLLECTING


def test_a_robot_the_user_does_not_own_is_refused_and_nothing_is_stored(owner):
    someone_elses = RobotClientFactory(name="not-yours")
    with pytest.raises(InvalidInput) as refused:
        _request(owner, someone_elses)
    assert refused.value.field == "client"
    assert not ImitationRequest.objects.exists() and not Campaign.objects.exists()


def test_an_unnamed_colour_in_the_users_model_is_refused(owner, robot_of):
    with pytest.raises(InvalidInput) as refused:
        imitation_request_create(
            owner=owner,
            client=robot_of,
            grid=list(grid_from_rows(list(TREE))),
            class_name="tree",
            part_names=["", "trunk", "leaves", ""],
        )
    assert refused.value.field == "part_names[0]"
    assert not Campaign.objects.exists()


def test_the_seven_steps_end_with_the_chosen_model_built_and_rendered(owner, robot_of):
    request = _request(owner, robot_of, practice_builds=0)
    answer_build_hits(request.build_campaign, seed=1)
    request = imitation_request_advance(request_id=request.pk)
    assert request.status == ImitationRequest.Status.RATING
    assert not Assignment.objects.filter(
        hit__campaign=request.build_campaign, status="submitted"
    ).exists()  # the robot approved them
    rate = request.rate_campaign
    payloads = [h.payload for h in rate.hits.all()]
    assert all(len(p["models"]) <= 10 for p in payloads)
    assert {p["class_name"] for p in payloads} == {"tree", "car", "person"}

    answer_rate_hits(rate, raters=1)
    request = imitation_request_advance(request_id=request.pk)  # trains (eager) ...
    request = imitation_request_advance(request_id=request.pk)  # ... then infers
    assert request.status == ImitationRequest.Status.CHOOSING, request.error
    version = GoalModelVersion.objects.get(pk=request.goal_model_id)
    assert version.specified == "full" and version.campaign_ids == [request.build_campaign_id]
    assert request.inference["trained_on"]["specified"] == "full"
    scores = [c["score"] for c in request.candidates["candidates"]]
    assert scores == ["d", "sd", "vd"]
    assert request.candidates["class_name"] == "tree"

    state = selectors.imitation_state(request)
    assert [s["state"] for s in state["steps"]] == ["done"] * 5 + ["current", "waiting"]

    request = imitation_request_choose(request=request, score="vd")
    request.refresh_from_db()
    job = RobotJob.objects.get(pk=request.job_id)
    assert job.key == f"imitation:{request.pk}" and job.payload["score"] == "vd"
    assert job.status == RobotJob.Status.DONE  # the platform's arm (eager task) built it
    assert isinstance(job.outcome["success"], bool) and job.outcome["n_blocks"] > 0
    assert isinstance(job.outcome["render_image_id"], int)
    assert request.status == ImitationRequest.Status.DONE
    assert imitation_request_choose(request=request, score="vd").job_id == job.pk
    with pytest.raises(ImitationRequestConflict):
        imitation_request_choose(request=request, score="d")


def test_a_campaign_that_ends_with_one_class_fails_the_request_at_step_2(owner, robot_of):
    from hits.models import HIT
    from hits.services import assignment_accept, assignment_submit, campaign_finish
    from tests.robots.factories import _plain_user, crowd_grid

    request = _request(owner, robot_of, distractors=1, demos_per_class=1)
    tree_hit = HIT.objects.filter(campaign=request.build_campaign).order_by("id").first()
    assignment = assignment_accept(hit=tree_hit, worker=_plain_user("lonely-builder"))
    names = tree_hit.payload["part_names"]
    assignment_submit(
        assignment=assignment,
        answer={"cells": crowd_grid("tree", names, 3), "title": "", "part_names": names},
    )
    campaign_finish(campaign=request.build_campaign)  # its lifetime ran out, say
    request = imitation_request_advance(request_id=request.pk)
    assert request.status == ImitationRequest.Status.FAILED
    assert "at least two" in request.error
    steps = selectors.imitation_state(request)["steps"]
    assert [s["state"] for s in steps[:3]] == ["done", "failed", "waiting"]
    assert request.rate_campaign is None
