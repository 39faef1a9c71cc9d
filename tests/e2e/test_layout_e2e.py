"""The pages as a person sees them in Chromium: nothing wider than a phone, no console errors
(a missing favicon was one on every page), the build palette drawn right."""

from __future__ import annotations

from datetime import timedelta
from decimal import Decimal

import pytest
from django.utils import timezone

from crowdplatform.accounts.services import requester_create
from hits.models import Assignment
from hits.services import HitItem, campaign_create
from tests.e2e.conftest import login
from tests.factories import PASSWORD, UserFactory
from tilegame.models import PlayerStats

pytestmark = [pytest.mark.e2e, pytest.mark.django_db(transaction=True)]

PHONE = {"width": 390, "height": 844}
HOUSE = {"class_name": "house", "part_names": ["roof", "wall", "window", "door"]}


def build_campaign(requester, n_hits: int = 3):
    return campaign_create(
        kind="build",
        title="Build a rather long-named model for the demonstration robot",
        reward=Decimal("0.25"),
        assignments_per_hit=1,
        assignment_duration=timedelta(minutes=30),
        lifetime=timedelta(days=3),
        auto_approval_delay=timedelta(days=3),
        config={"data_source": "crowd", "instruction_variant": "concise", "specified": "full"},
        items=[HitItem(payload=HOUSE) for _ in range(n_hits)],
        owner_user=requester,
        publish=True,
    )


@pytest.fixture
def phone(browser, live_server):
    context = browser.new_context(
        base_url=live_server.url, viewport=PHONE, is_mobile=True, has_touch=True
    )
    context.set_default_timeout(15000)
    tab = context.new_page()
    tab.problems = []
    tab.on("console", lambda m: m.type == "error" and tab.problems.append(f"{tab.url}: {m.text}"))
    tab.on("pageerror", lambda e: tab.problems.append(f"{tab.url}: {e}"))
    yield tab
    context.close()


def test_worker_pages_fit_a_phone_and_log_no_errors(phone):
    requester = requester_create(username="rita", password=PASSWORD)
    worker = UserFactory(username="walt")
    campaign = build_campaign(requester)
    now = timezone.now()
    for hit, status in zip(campaign.hits.all(), ("submitted", "approved", "rejected"), strict=True):
        Assignment.objects.create(
            hit=hit,
            worker=worker,
            status=status,
            accepted_at=now,
            deadline=now + timedelta(minutes=30),
            submitted_at=now,
            answer={"cells": [1] * 3 + [0] * 78, "title": "", "part_names": HOUSE["part_names"]},
            reviewed_at=None if status == "submitted" else now,
            feedback="Thanks" if status != "submitted" else "",
        )
    PlayerStats.objects.create(player=worker, level=4, xp=1234, total_score=930, games=2)

    login(phone, "walt", PASSWORD)
    for url in ("/", "/hits/", "/hits/mine/", "/hits/qualifications/", "/leaderboard/"):
        phone.goto(url)
        phone.wait_for_load_state("load")
        width = phone.evaluate("document.documentElement.scrollWidth")
        assert width <= PHONE["width"], f"{url} is {width}px wide on a {PHONE['width']}px phone"
    # the wide table still shows every column: it scrolls inside its panel
    phone.goto("/hits/mine/")
    table = phone.locator("#my-work")
    assert table.evaluate("t => t.scrollWidth > t.clientWidth")
    assert phone.locator("#my-work th", has_text="Note").count() == 1
    assert phone.problems == []


def _fill_yellow(tab) -> None:
    tab.goto("/hits/")
    tab.get_by_role("button", name="Accept & work").click()
    tab.wait_for_selector("#build-kind[data-ready='1']")
    tab.click(".palette-btn[data-code='2']")  # yellow, selected: the widest label
    for i in range(15):
        tab.locator(".build-cell").nth(i).click()
    assert tab.inner_text("[data-count='2']") == "15"


def _palette_problems(tab) -> list[str]:
    return tab.evaluate(
        """() => [...document.querySelectorAll('.palette-btn')].flatMap((b) => {
            const s = b.querySelector('.swatch').getBoundingClientRect();
            const out = [];
            if (b.scrollWidth > b.clientWidth) out.push(b.textContent.trim() + ' overflows');
            if (Math.abs(s.width - s.height) > 0.5) out.push(b.textContent.trim() + ' swatch');
            return out;
        })"""
    )


def test_the_palette_labels_fit_their_buttons_on_a_laptop_and_a_phone(page, phone):
    requester = requester_create(username="rita", password=PASSWORD)
    build_campaign(requester, n_hits=2)
    UserFactory(username="walt")
    UserFactory(username="wanda")
    login(page, "walt", PASSWORD)
    _fill_yellow(page)
    assert _palette_problems(page) == []
    login(phone, "wanda", PASSWORD)
    _fill_yellow(phone)
    assert _palette_problems(phone) == []


def test_the_review_list_draws_ten_rated_models_compactly_and_square(page):
    from tests.hits.factories_kinds import AssignmentFactory, CampaignFactory, cells_with, rate_hit

    requester = requester_create(username="rita", password=PASSWORD)
    campaign = CampaignFactory(kind="rate", config={}, owner_user=requester, title="Rate houses")
    models = {f"house:{i}": cells_with(red=list(range(i + 1)), blue=[40]) for i in range(10)}
    AssignmentFactory(
        hit=rate_hit(models, campaign=campaign),
        status="submitted",
        reviewed_at=None,
        answer={"ratings": {key: 1 + i % 5 for i, key in enumerate(models)}},
    )
    login(page, "rita", PASSWORD)
    page.goto("/admin/hits/assignment/?status__exact=submitted")
    cell = page.locator("#result_list td.field-answer_html")
    assert cell.locator("table.hit-grid").count() == 10
    assert cell.bounding_box()["height"] < 700  # rows of drawings, not one tall column
    for grid in cell.locator("table.hit-grid").all():
        box = grid.bounding_box()
        assert (
            abs(box["width"] - box["height"]) < 3
        )  # the admin's table width no longer stretches it
