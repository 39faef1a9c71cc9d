"""The robot's user in Chromium (seed 000 §V-A): builds a tree on the grid and names its
parts, sees the progress list, then (the crowd's and the robot's steps done quickly by the
services) picks one of the three candidates drawn side by side and sees the robot's build.
At desktop width and on a 390 px phone; a reload keeps everything."""

from __future__ import annotations

import tempfile

import pytest

from robots.jobs.models import RobotJob
from robots.learning.models import ImitationRequest
from tests.e2e.conftest import login
from tests.factories import PASSWORD, RobotClientFactory, UserFactory
from tests.robots.factories import imitation_at_choosing

expect = pytest.importorskip("playwright.sync_api").expect

pytestmark = [pytest.mark.e2e, pytest.mark.django_db(transaction=True)]

DESKTOP = {"width": 1280, "height": 900}
TABLET = {"width": 768, "height": 1024}
PHONE = {"width": 390, "height": 844}
SHOTS = tempfile.gettempdir()  # screenshots for a human look; nothing asserts on them
# (row, col, colour code): leaves green, fruit red, trunk yellow
TREE = (
    [(1, c, 3) for c in (3, 4, 5)]
    + [(2, c, 3) for c in (2, 3, 5, 6)]
    + [(2, 4, 1)]
    + [(3, c, 3) for c in (3, 4, 5)]
    + [(4, 4, 2), (5, 4, 2)]
)


@pytest.fixture
def tab(browser, live_server, request):
    viewport = request.param
    context = browser.new_context(
        base_url=live_server.url,
        viewport=viewport,
        is_mobile=viewport["width"] < 500,
        has_touch=viewport["width"] < 500,
    )
    context.set_default_timeout(20000)
    page = context.new_page()
    page.problems = []
    page.on("console", lambda m: m.type == "error" and page.problems.append(m.text))
    page.on("pageerror", lambda e: page.problems.append(str(e)))
    page.viewport = viewport
    yield page
    context.close()


def _fits(page) -> None:
    width = page.evaluate("document.documentElement.scrollWidth")
    assert width <= page.viewport["width"], f"{page.url} is {width}px wide"


def _build_tree(page) -> None:
    page.wait_for_selector("#imitate-builder[data-ready='1']")
    page.fill("#imitate-class-name", "tree")
    current = None
    for r, c, code in TREE:
        if code != current:
            page.locator(f".palette-btn[data-code='{code}']").click()
            current = code
        page.locator(f".build-cell[data-row='{r}'][data-col='{c}']").click()
    assert page.locator(".count[data-count='3']").inner_text() == "10"


@pytest.mark.parametrize("tab", [DESKTOP, TABLET, PHONE], indirect=True, ids=["1280", "768", "390"])
def test_the_user_builds_a_model_then_picks_a_candidate_and_sees_the_build(tab):
    owner = UserFactory(username="uma")
    robot = RobotClientFactory(name="gambit", owner=owner)
    login(tab, "uma", PASSWORD)
    tab.goto("/imitate/")
    _fits(tab)
    _build_tree(tab)

    # unnamed parts are stopped in the page; nothing is posted
    tab.locator("#imitate-submit").click()
    assert "Name the red part" in tab.locator("#build-message").inner_text()
    assert not ImitationRequest.objects.exists()
    tab.fill(".part-input[data-code='1']", "fruit")
    tab.fill(".part-input[data-code='2']", "trunk")
    tab.fill(".part-input[data-code='3']", "leaves")
    tab.fill("input[name=demos_per_class]", "2")
    tab.fill("input[name=distractors]", "2")
    tab.select_option("select[name=builder]", "robot")
    tab.locator("#imitate-submit").click()
    tab.wait_for_url("**/imitate/*/")

    request = ImitationRequest.objects.get()
    assert request.client == robot and request.part_names == ["fruit", "trunk", "leaves", ""]
    assert sum(1 for c in request.grid if c) == len(TREE)
    steps = tab.locator("#imitation-steps .step")
    expect(steps).to_have_count(7)
    expect(steps.nth(1)).to_have_attribute("data-state", "current")
    expect(tab.locator(".your-model .grid-cell")).to_have_count(81)
    _fits(tab)

    # the crowd's, the training's and the inference's steps, done quickly by the services
    imitation_at_choosing(request)
    tab.reload()
    expect(steps.nth(5)).to_have_attribute("data-state", "current")
    cards = tab.locator(".candidate")
    expect(cards).to_have_count(3)
    for k in range(3):
        expect(cards.nth(k).locator(".grid-cell")).to_have_count(81)
    boxes = [cards.nth(k).bounding_box() for k in range(3)]
    if tab.viewport["width"] >= 700:  # side by side
        assert boxes[0]["y"] == boxes[1]["y"] == boxes[2]["y"]
        assert boxes[0]["x"] < boxes[1]["x"] < boxes[2]["x"]
    _fits(tab)
    tab.screenshot(path=f"{SHOTS}/imitate_{tab.viewport['width']}.png", full_page=True)

    cards.nth(2).get_by_role("button", name="Build this one").click()
    tab.wait_for_url(f"**/imitate/{request.pk}/")
    expect(tab.locator(".candidate.chosen")).to_have_attribute("data-score", "vd")
    expect(tab.locator("#build-outcome")).to_contain_text("waiting for gambit")
    job = RobotJob.objects.get()
    assert job.payload["score"] == "vd" and job.client == robot

    # the robot builds it (its report, as the job API stores it) and the page moves on
    from robots.jobs.services import job_claim, job_finish

    claimed = job_claim(client=robot, claim_id="e2e")[0]
    job_finish(
        client=robot,
        job_id=claimed.pk,
        claim_id="e2e",
        status="done",
        outcome={"success": True, "n_blocks": 9, "n_success": 9, "max_displacement": 0.002},
    )
    expect(tab.locator("#build-outcome")).to_contain_text("every block", timeout=15000)
    expect(steps.nth(6)).to_have_attribute("data-state", "done")
    tab.reload()
    expect(tab.locator("#build-outcome")).to_contain_text("every block")
    _fits(tab)
    assert tab.problems == []


@pytest.mark.parametrize("tab", [PHONE], indirect=True, ids=["390"])
def test_a_person_without_a_robot_is_told_so(tab):
    UserFactory(username="walt")
    login(tab, "walt", PASSWORD)
    tab.goto("/imitate/")
    expect(tab.locator("#no-robot h1")).to_have_text("You have no robot to teach")
    _fits(tab)
