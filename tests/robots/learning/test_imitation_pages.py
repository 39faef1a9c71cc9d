"""The robot's user's pages (/imitate/): who may open them, what a user sees at each step,
and that a reload shows the same state (it is all in the database)."""

from __future__ import annotations

import json
import re

import pytest
from django.test import Client

from crowdplatform.media.services import image_store
from hits.models import Campaign
from robots.jobs.models import RobotJob
from robots.jobs.services import job_claim, job_finish
from robots.learning.imitation_requests import imitation_request_create
from robots.learning.models import ImitationRequest
from tests.factories import RobotClientFactory, UserFactory
from tests.robots.factories import TREE, grid_from_rows, imitation_at_choosing

pytestmark = pytest.mark.django_db

GRID = list(grid_from_rows(list(TREE)))


@pytest.fixture
def owner():
    return UserFactory(username="uma")


@pytest.fixture
def robot_of(owner):
    return RobotClientFactory(name="gambit", owner=owner)


@pytest.fixture
def browser(owner):
    client = Client()
    client.force_login(owner)
    return client


def _form(robot, **extra):
    return {
        "robot": str(robot.pk),
        "class_name": "tree",
        "part_red": "fruit",
        "part_yellow": "trunk",
        "part_green": "leaves",
        "part_blue": "",
        "grid": json.dumps(GRID),
        "demos_per_class": "3",
        "distractors": "2",
        "raters_per_hit": "1",
        "practice_builds": "0",
        "builder": "robot",
        **extra,
    }


def _request(owner, robot):
    return imitation_request_create(
        owner=owner,
        client=robot,
        grid=GRID,
        class_name="tree",
        part_names=["fruit", "trunk", "leaves", ""],
        demos_per_class=2,
        distractors=2,
        builder="robot",
    )


def _steps(html: str) -> list[tuple[str, str]]:
    return re.findall(r'data-step="(\d)" data-state="(\w+)"', html)


def test_the_owner_builds_a_model_and_the_robot_posts_its_campaign(browser, robot_of):
    page = browser.get("/imitate/")
    assert page.status_code == 200 and b'id="imitate-builder"' in page.content
    assert b"gambit" in page.content
    response = browser.post("/imitate/", _form(robot_of))
    request = ImitationRequest.objects.get()
    assert response.status_code == 302 and response["Location"] == f"/imitate/{request.pk}/"
    assert request.build_campaign.owner_client == robot_of
    detail = browser.get(response["Location"]).content.decode()
    assert _steps(detail)[:3] == [("1", "done"), ("2", "current"), ("3", "waiting")]
    assert "0 of 9 models approved" in detail


@pytest.mark.parametrize(
    ("field", "change", "message"),
    [
        ("class_name", {"class_name": " "}, "class name"),
        ("grid", {"grid": json.dumps([0] * 81)}, "at least one block"),
        ("part_names", {"part_red": ""}, "Name the red part"),
        ("demos_per_class", {"demos_per_class": "1000"}, "from 1 to 100"),
        ("builder", {"builder": "someone"}, "platform or robot"),
    ],
)
def test_bad_input_is_a_400_naming_the_field_and_nothing_is_posted(
    browser, robot_of, field, change, message
):
    response = browser.post("/imitate/", _form(robot_of, **change))
    assert response.status_code == 400
    assert message in response.content.decode()
    assert not ImitationRequest.objects.exists() and not Campaign.objects.exists()


def test_a_person_who_owns_no_robot_gets_a_clear_refusal_and_nothing_happens(worker, robot_of):
    client = Client()
    client.force_login(worker)
    for method in ("get", "post"):
        response = getattr(client, method)("/imitate/", _form(robot_of))
        assert response.status_code == 403
        assert "You have no robot to teach" in response.content.decode()
    assert not ImitationRequest.objects.exists()


def test_a_stranger_never_sees_or_changes_someone_elses_request(owner, robot_of):
    request = imitation_at_choosing(_request(owner, robot_of))
    mallory = UserFactory(username="mallory-imitate")
    RobotClientFactory(name="mallorys-robot", owner=mallory)
    plain_worker = UserFactory(username="walter")
    for person in (mallory, plain_worker):
        client = Client()
        client.force_login(person)
        base = f"/imitate/{request.pk}/"
        for method, path in [
            ("get", base),
            ("get", base + "state/"),
            ("post", base + "advance/"),
            ("post", base + "choose/"),
            ("get", base + "render.png"),
        ]:
            response = getattr(client, method)(path, {"score": "d"} if "choose" in path else {})
            assert response.status_code in (403, 404), (person.username, path)
            assert b"gambit" not in response.content
    request.refresh_from_db()
    assert request.status == "choosing" and not request.chosen and request.job_id is None
    assert not RobotJob.objects.exists()


def test_a_reload_shows_the_same_step_candidates_and_choice(browser, owner, robot_of):
    request = imitation_at_choosing(_request(owner, robot_of))
    first = browser.get(f"/imitate/{request.pk}/").content.decode()
    again = browser.get(f"/imitate/{request.pk}/").content.decode()
    assert (
        _steps(first)
        == _steps(again)
        == [
            *[(str(n), "done") for n in range(1, 6)],
            ("6", "current"),
            ("7", "waiting"),
        ]
    )
    assert first.count("Build this one") == 3
    assert re.findall(r'class="candidate[^"]*" data-score="(\w+)"', first) == ["d", "sd", "vd"]

    chosen = browser.post(f"/imitate/{request.pk}/choose/", {"score": "sd"})
    assert chosen.status_code == 302
    after = browser.get(f"/imitate/{request.pk}/").content.decode()
    assert "Build this one" not in after and "Your choice" in after
    assert ("7", "current") in _steps(after)
    state = browser.get(f"/imitate/{request.pk}/state/").json()
    assert state["chosen"] == "sd" and state["job"]["status"] == "pending"
    assert "waiting for gambit to claim" in after


def test_the_user_sees_the_robots_outcome_and_render_once_it_reports(browser, owner, robot_of):
    from PIL import Image as PILImage

    request = imitation_at_choosing(_request(owner, robot_of))
    browser.post(f"/imitate/{request.pk}/choose/", {"score": "d"})
    request.refresh_from_db()
    assert browser.get(f"/imitate/{request.pk}/render.png").status_code == 404
    job = job_claim(client=robot_of, claim_id="c1")[0]
    import io

    buffer = io.BytesIO()
    PILImage.new("RGB", (32, 24), (200, 30, 30)).save(buffer, format="PNG")
    image, _ = image_store(upload=buffer.getvalue(), client=robot_of)
    job_finish(
        client=robot_of,
        job_id=job.pk,
        claim_id="c1",
        status="done",
        outcome={"success": True, "n_blocks": 16, "n_success": 16, "render_image_id": image.pk},
    )
    state = browser.post(f"/imitate/{request.pk}/advance/").json()
    assert state["status"] == "done" and state["job"]["outcome"]["success"] is True
    page = browser.get(f"/imitate/{request.pk}/").content.decode()
    assert "every block is where it belongs" in page and 'id="built-render"' in page
    png = browser.get(f"/imitate/{request.pk}/render.png")
    assert png.status_code == 200 and png["Content-Type"] == "image/png"
    assert _steps(page)[-1] == ("7", "done")


def test_a_render_of_another_robots_image_is_not_served(browser, owner, robot_of):
    from PIL import Image as PILImage

    request = imitation_at_choosing(_request(owner, robot_of))
    browser.post(f"/imitate/{request.pk}/choose/", {"score": "d"})
    other = RobotClientFactory(name="other-robot")
    import io

    buffer = io.BytesIO()
    PILImage.new("RGB", (16, 16), (0, 0, 200)).save(buffer, format="PNG")
    theirs, _ = image_store(upload=buffer.getvalue(), client=other)
    job = job_claim(client=robot_of, claim_id="c2")[0]
    job_finish(
        client=robot_of,
        job_id=job.pk,
        claim_id="c2",
        status="done",
        outcome={"success": False, "render_image_id": theirs.pk},
    )
    assert browser.get(f"/imitate/{request.pk}/render.png").status_code == 404


def test_the_profile_links_robot_owners_to_the_page_and_nobody_else(browser, robot_of, worker):
    assert 'id="teach-robot"' in browser.get("/accounts/profile/").content.decode()
    client = Client()
    client.force_login(worker)
    assert 'id="teach-robot"' not in client.get("/accounts/profile/").content.decode()


def test_the_json_state_and_advance_are_the_owners_only_and_match_the_page(
    browser, owner, robot_of
):
    request = _request(owner, robot_of)
    state = browser.get(f"/imitate/{request.pk}/state/").json()
    assert state["status"] == "collecting" and state["build_campaign"]["progress"]["needed"] == 6
    moved = browser.post(f"/imitate/{request.pk}/advance/").json()
    assert moved["steps"] == state["steps"]  # nothing to do yet: no answers
