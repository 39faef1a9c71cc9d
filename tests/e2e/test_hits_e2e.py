"""The build and rate kinds in Chromium: a worker builds a model on the grid (the counters stop
at 15), submits, and the requester reviews the drawn grid in the admin and approves it; a
worker rates ten models."""

from __future__ import annotations

import tempfile
from datetime import timedelta
from decimal import Decimal

import pytest

from crowdplatform.accounts.services import requester_create
from hits.models import Assignment, LedgerEntry
from hits.services import HitItem, campaign_create
from tests.e2e.conftest import login
from tests.factories import PASSWORD, UserFactory

expect = pytest.importorskip("playwright.sync_api").expect

pytestmark = [pytest.mark.e2e, pytest.mark.django_db(transaction=True)]

SHOTS = tempfile.gettempdir()  # screenshots for a human look; nothing asserts on them


def _campaign(requester, *, kind, config, payloads, title):
    return campaign_create(
        kind=kind,
        title=title,
        reward=Decimal("0.25"),
        assignments_per_hit=1,
        assignment_duration=timedelta(minutes=30),
        lifetime=timedelta(days=3),
        auto_approval_delay=timedelta(days=3),
        config=config,
        items=[HitItem(payload=p) for p in payloads],
        owner_user=requester,
        publish=True,
    )


def _accept(page, title):
    page.goto("/hits/")
    offer = page.locator("article.hit-offer", has_text=title)
    offer.get_by_role("button", name="Accept & work").click()
    page.wait_for_selector("#hit-form .hitkind[data-ready='1']")


def cell(page, row, col):
    return page.locator(f".build-cell[data-row='{row}'][data-col='{col}']")


def test_worker_builds_a_model_and_the_requester_approves_it(page):
    requester = requester_create(username="rita", password=PASSWORD)
    worker = UserFactory(username="walt")
    campaign = _campaign(
        requester,
        kind="build",
        title="Build a turtle for the robot",
        config={"data_source": "crowd", "instruction_variant": "detailed", "specified": "partial"},
        payloads=[{"class_name": "turtle"}],
    )

    login(page, "walt", PASSWORD)
    _accept(page, "Build a turtle for the robot")
    assert page.locator(".kind-header").inner_text() == "Build a TURTLE"
    red = page.locator(".palette-btn[data-code='1']")
    red_count = page.locator(".count[data-count='1']")

    # 15 red blocks fill rows 0 and 1 (9 + 6 cells); the 16th click adds nothing
    targets = [(0, c) for c in range(9)] + [(1, c) for c in range(6)]
    for r, c in targets:
        cell(page, r, c).click()
    assert red_count.inner_text() == "15"
    assert red.is_disabled()
    cell(page, 4, 4).click()
    assert cell(page, 4, 4).get_attribute("data-code") == "0"
    assert red_count.inner_text() == "15"
    assert "All 15 red blocks are used" in page.locator("#build-message").inner_text()
    # removing a red block frees one: the button comes back
    cell(page, 1, 5).click()
    assert red_count.inner_text() == "14" and not red.is_disabled()

    # two green blocks for the head
    page.locator(".palette-btn[data-code='3']").click()
    cell(page, 2, 4).click()
    cell(page, 2, 5).click()
    assert page.locator(".count[data-count='3']").inner_text() == "2"

    # partially specified: submitting without the part names is stopped in the page
    page.click("#hit-submit")
    assert "Name the red part" in page.locator("#build-message").inner_text()
    assert Assignment.objects.get(worker=worker).status == "accepted"
    page.fill(".part-input[data-code='1']", "shell")
    page.fill(".part-input[data-code='3']", "head")
    page.fill("#build-title", "Slow Sam")
    page.screenshot(path=f"{SHOTS}/hits_build_task.png", full_page=True)
    page.click("#hit-submit")
    page.wait_for_url("**/hits/")
    assert "Submitted" in page.locator(".messages").inner_text()

    assignment = Assignment.objects.get(worker=worker)
    assert assignment.status == "submitted"
    assert assignment.answer["title"] == "Slow Sam"
    assert assignment.answer["part_names"] == ["shell", "", "head", ""]
    cells = assignment.answer["cells"]
    assert cells.count(1) == 14 and cells.count(3) == 2 and cells[4 * 9 + 4] == 0

    # the requester reviews the drawn grid in the admin and approves the assignment
    page.context.clear_cookies()
    login(page, "rita", PASSWORD)
    _admin_approve(page, assignment)
    assignment.refresh_from_db()
    assert assignment.status == "approved"
    reward = LedgerEntry.objects.get(worker=worker, kind="reward")
    assert reward.amount == Decimal("0.25") and reward.assignment_id == assignment.pk
    assert reward.campaign_id == campaign.pk


def _admin_approve(page, assignment):
    """Find the submitted assignment in the admin, check the grid is drawn, approve it."""
    page.goto("/admin/")
    page.get_by_role("link", name="Assignments").first.click()
    page.goto(page.url.split("?")[0] + "?status__exact=submitted")
    rows = page.locator("#result_list > tbody > tr")
    expect(rows).to_have_count(1)
    listed = rows.first.locator("table.hit-grid")
    assert listed.locator("td[title='red']").count() == 14  # drawn in the list already
    rows.first.locator("th a, td a").first.click()
    page.wait_for_selector("#assignment-review")
    grid = page.locator("table.hit-grid")
    expect(grid).to_have_count(1)
    assert grid.locator("td").count() == 81
    assert grid.locator("td[title='red']").count() == 14
    assert grid.locator("td[title='green']").count() == 2
    review = page.locator(".hit-answer-build").inner_text()
    assert "turtle" in review and "Slow Sam" in review and "shell" in review and "head" in review
    page.screenshot(path=f"{SHOTS}/hits_build_review.png", full_page=True)
    page.fill("#review-reason", "Nice turtle")
    page.click("#review-approve")
    expect(page.locator(".messagelist")).to_contain_text("Approved")
    expect(page.locator("#assignment-review")).to_contain_text("approved")


def test_worker_rates_ten_models(page):
    requester = requester_create(username="rita", password=PASSWORD)
    worker = UserFactory(username="wendy")
    models = []
    for i in range(10):
        cells = [0] * 81
        for j in range(i + 1):
            cells[j] = 1 + j % 4
        models.append({"id": f"assignment:{100 + i}", "grid": cells})
    _campaign(
        requester,
        kind="rate",
        title="Rate houses",
        config={},
        payloads=[{"class_name": "house", "models": models}],
    )
    login(page, "wendy", PASSWORD)
    _accept(page, "Rate houses")
    expect(page.locator(".rate-grid .grid-cell")).to_have_count(810)
    # model 3 has 3 blocks: red, yellow, green
    assert page.locator(".rate-grid").nth(2).get_attribute("aria-label") == (
        "Model 3: 1 red, 1 yellow, 1 green"
    )
    for i in range(9):
        page.locator(f"label[for='rate-{i}-{1 + i % 5}']").click()
    page.click("#hit-submit")
    assert "missing: model 10" in page.locator("#rate-message").inner_text()
    assert Assignment.objects.get(worker=worker).status == "accepted"
    page.get_by_label("5 (excellent) for model 10").check()
    page.screenshot(path=f"{SHOTS}/hits_rate_task.png", full_page=True)
    page.click("#hit-submit")
    page.wait_for_url("**/hits/")
    assignment = Assignment.objects.get(worker=worker)
    assert assignment.status == "submitted"
    expected = {m["id"]: 1 + i % 5 for i, m in enumerate(models)}
    expected["assignment:109"] = 5
    assert assignment.answer == {"ratings": expected}


@pytest.mark.parametrize("width", [1280, 390])
def test_worker_compares_three_candidates_with_their_model_beside_them(page, width):
    page.set_viewport_size({"width": width, "height": 900})
    requester = requester_create(username="rita", password=PASSWORD)
    worker = UserFactory(username="una")
    kind_payload = {
        "class_name": "snake",
        "question": "imitation",
        "reference": [3 if 36 <= i < 41 else 0 for i in range(81)],
        "models": [
            {"id": name, "grid": [3 if 36 <= i < 36 + n else 0 for i in range(81)]}
            for name, n in (("d", 2), ("sd", 4), ("vd", 5))
        ],
    }
    _campaign(
        requester, kind="compare", title="Which imitates best", config={}, payloads=[kind_payload]
    )
    login(page, "una", PASSWORD)
    _accept(page, "Which imitates best")
    expect(page.locator(".kind-header")).to_contain_text("imitates your model best")
    # your model (5 green blocks) is drawn beside the three candidates
    expect(page.locator(".compare-reference .grid-cell")).to_have_count(81)
    assert page.locator(".compare-reference .rate-grid").get_attribute("aria-label") == (
        "Your model: 5 green"
    )
    expect(page.locator(".rate-model")).to_have_count(3)
    for i, value in enumerate((1, 3, 5)):
        page.locator(f"label[for='rate-{i}-{value}']").click()
    page.screenshot(path=f"{SHOTS}/hits_compare_{width}.png", full_page=True)
    page.click("#hit-submit")
    page.wait_for_url("**/hits/")
    assignment = Assignment.objects.get(worker=worker)
    assert assignment.answer == {"ratings": {"d": 1, "sd": 3, "vd": 5}}


def test_work_is_never_lost_when_the_time_runs_out(page):
    """At 0 the page says the assignment expired; Submit then keeps the work on the page and
    offers the HIT again; taking it up brings the ratings back and they can be submitted."""
    from django.utils import timezone

    requester = requester_create(username="rita", password=PASSWORD)
    worker = UserFactory(username="tim")
    models = [{"id": f"m{i}", "grid": [1 if j <= i else 0 for j in range(81)]} for i in range(3)]
    _campaign(
        requester,
        kind="rate",
        title="Rate quickly",
        config={},
        payloads=[{"class_name": "house", "models": models}],
    )
    login(page, "tim", PASSWORD)
    _accept(page, "Rate quickly")
    assignment = Assignment.objects.get(worker=worker)
    Assignment.objects.filter(pk=assignment.pk).update(
        deadline=timezone.now() + timedelta(seconds=3)
    )
    page.reload()
    page.wait_for_selector("#hit-form .hitkind[data-ready='1']")
    for i, value in enumerate((2, 4, 5)):
        page.locator(f"label[for='rate-{i}-{value}']").click()
    expect(page.locator("#hit-timeout")).to_be_visible(timeout=8000)
    assert "expired" in page.inner_text("#hit-timeout")
    assert page.locator("#hit-bar").is_visible()  # the bar with the time stays in view
    page.click("#hit-submit")
    expect(page.locator("#hit-expired")).to_contain_text("your work is kept")
    expect(page.locator("label.star.lit")).to_have_count(2 + 4 + 5)  # the ratings still shown
    page.click("#hit-reaccept")
    page.wait_for_selector("#hit-form .hitkind[data-ready='1']")
    expect(page.locator("ul.messages")).to_contain_text("your work is back")
    expect(page.locator("label.star.lit")).to_have_count(11)
    page.click("#hit-submit")
    page.wait_for_url("**/hits/")
    assignment.refresh_from_db()
    assert assignment.status == "submitted"
    assert assignment.answer == {"ratings": {"m0": 2, "m1": 4, "m2": 5}}
