"""The outline kind in Chromium: a worker draws two polygons over the picture and names them,
using zoom, pan, undo, a vertex drag and delete, then submits -- with a mouse on a desktop
and with touch (taps, a two-finger pinch, a finger drag) on a phone-sized screen."""

from __future__ import annotations

import io
import tempfile
from datetime import timedelta
from decimal import Decimal

import pytest
from PIL import Image as PILImage
from PIL import ImageDraw

from crowdplatform.accounts.services import requester_create
from crowdplatform.media.services import image_store
from hits.models import Assignment
from hits.services import HitItem, campaign_create
from tests.e2e.conftest import login
from tests.factories import PASSWORD, UserFactory

expect = pytest.importorskip("playwright.sync_api").expect

pytestmark = [pytest.mark.e2e, pytest.mark.django_db(transaction=True)]

SHOTS = tempfile.gettempdir()  # screenshots for a human look; nothing asserts on them
W, H = 400, 300
TITLE = "Outline the objects on the table"
BOX = [(40, 40), (160, 40), (160, 140), (40, 140)]
BALL = [(280, 130), (330, 170), (310, 230), (250, 230), (230, 170)]


def _picture() -> bytes:
    img = PILImage.new("RGB", (W, H), (236, 230, 220))
    draw = ImageDraw.Draw(img)
    draw.rectangle([40, 40, 160, 140], fill=(200, 60, 50))
    draw.ellipse([230, 130, 330, 230], fill=(60, 90, 200))
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue()


def _campaign():
    from crowdplatform.accounts.services import robot_client_create

    requester = requester_create(username="rita", password=PASSWORD)
    robot, _ = robot_client_create(name="rita-robot", owner=requester)
    data = _picture()
    image, _ = image_store(upload=data, client=robot)  # the requester's robot's image
    campaign_create(
        kind="outline",
        title=TITLE,
        reward=Decimal("0.20"),
        assignments_per_hit=1,
        assignment_duration=timedelta(minutes=30),
        lifetime=timedelta(days=3),
        auto_approval_delay=timedelta(days=3),
        config={},
        items=[HitItem(payload={"image_id": image.pk})],
        owner_user=requester,
        publish=True,
    )
    return image, data


def _serve_picture(page, image, data):
    """The live server may not serve uploads; the browser gets the picture from here."""
    page.route(
        f"**{image.file.url}*",  # signed: ?expires=&signature=
        lambda route: route.fulfill(status=200, body=data, content_type="image/png"),
    )


def _accept(page):
    page.goto("/hits/")
    page.locator("article.hit-offer", has_text=TITLE).get_by_role(
        "button", name="Accept & work"
    ).click()
    page.wait_for_selector("#outline-kind[data-ready='1']")


def at(page, x, y):
    """Viewport coordinates of picture point (x, y) under the current zoom and pan."""
    return page.evaluate(
        """([x, y]) => {
          const svg = document.getElementById("outline-svg");
          const r = svg.getBoundingClientRect();
          if (r.top < 0 || r.bottom > innerHeight) { svg.scrollIntoView({block: "start"}); }
          const b = svg.getBoundingClientRect();
          const v = svg.viewBox.baseVal;
          return [b.left + (x - v.x) * b.width / v.width, b.top + (y - v.y) * b.height / v.height];
        }""",
        [x, y],
    )


def view_box(page):
    return [float(v) for v in page.locator("#outline-svg").get_attribute("viewBox").split()]


def _answer(worker):
    assignment = Assignment.objects.get(worker=worker)
    assert assignment.status == "submitted"
    return assignment.answer


def _close_to(p, q, tol=1.0):
    return abs(p[0] - q[0]) <= tol and abs(p[1] - q[1]) <= tol


def test_desktop_worker_draws_and_names_two_outlines(page):
    image, data = _campaign()
    worker = UserFactory(username="walt")
    _serve_picture(page, image, data)
    login(page, "walt", PASSWORD)
    _accept(page)
    items = page.locator(".outline-item")

    # outline 1: four corners, closed by clicking the first one again
    for x, y in [*BOX, BOX[0]]:
        page.mouse.click(*at(page, x, y))
    expect(items).to_have_count(1)
    expect(page.locator("#outline-name-0")).to_be_focused()
    page.fill("#outline-name-0", "box")

    # zoom in with the button, draw outline 2 in the zoomed view
    page.click("#outline-zoom-in")
    expect(page.locator("#outline-zoom")).to_have_text("150 %")
    assert view_box(page)[2] == pytest.approx(W / 1.5)
    for x, y in [*BALL, BALL[0]]:
        page.mouse.click(*at(page, x, y))
    expect(items).to_have_count(2)

    # drag corner 3 of the box (160, 140) to (170, 150)
    page.mouse.move(*at(page, 160, 140))
    page.mouse.down()
    page.mouse.move(*at(page, 165, 145), steps=3)
    page.mouse.move(*at(page, 170, 150), steps=3)
    page.mouse.up()

    # a stray corner is undone; a third outline is drawn and deleted
    page.mouse.click(*at(page, 200, 60))
    expect(items).to_have_count(3)
    page.click("#outline-undo")
    expect(items).to_have_count(2)
    for x, y in [(190, 200), (220, 200), (205, 240), (190, 200)]:
        page.mouse.click(*at(page, x, y))
    expect(items).to_have_count(3)
    page.get_by_role("button", name="Delete outline 3").click()
    expect(items).to_have_count(2)

    # the wheel zooms about the pointer; dragging the picture pans; Fit shows it all
    before = view_box(page)
    page.mouse.move(*at(page, 100, 100))
    page.mouse.wheel(0, -200)
    expect(page.locator("#outline-zoom")).not_to_have_text("150 %")
    zoomed = view_box(page)
    assert zoomed[2] < before[2]
    start = at(page, 200, 100)
    page.mouse.move(*start)
    page.mouse.down()
    page.mouse.move(start[0] + 60, start[1] + 40, steps=4)
    page.mouse.up()
    panned = view_box(page)
    assert panned[0] < zoomed[0] and panned[1] < zoomed[1]
    expect(items).to_have_count(2)  # a pan adds no corner
    page.click("#outline-fit")
    assert view_box(page) == [0, 0, W, H]

    # the second outline has no name yet: the page says so and nothing is sent
    page.click("#hit-submit")
    expect(page.locator("#outline-message")).to_contain_text("Type the name of outline 2")
    assert Assignment.objects.get(worker=worker).status == "accepted"
    page.fill("#outline-name-1", "ball")
    page.screenshot(path=f"{SHOTS}/hits_outline_task.png", full_page=True)
    page.click("#hit-submit")
    page.wait_for_url("**/hits/")

    got = _answer(worker)
    assert got["all_done"] is False
    assert [p["name"] for p in got["polygons"]] == ["box", "ball"]
    box, ball = (p["points"] for p in got["polygons"])
    expected_box = [BOX[0], BOX[1], (170, 150), BOX[3]]
    assert len(box) == 4 and all(_close_to(p, q) for p, q in zip(box, expected_box, strict=True))
    assert len(ball) == 5 and all(_close_to(p, q) for p, q in zip(ball, BALL, strict=True))


@pytest.fixture
def phone(browser, live_server):
    context = browser.new_context(
        base_url=live_server.url,
        viewport={"width": 390, "height": 844},
        is_mobile=True,
        has_touch=True,
    )
    context.set_default_timeout(15000)
    tab = context.new_page()
    tab.problems = []
    tab.on("pageerror", lambda e: tab.problems.append(str(e)))
    yield tab
    context.close()


def _touch(cdp, kind, points):
    cdp.send(
        "Input.dispatchTouchEvent",
        {
            "type": kind,
            "touchPoints": [{"x": x, "y": y, "id": i} for i, (x, y) in enumerate(points)],
        },
    )


def test_phone_worker_outlines_with_touch(phone):
    page = phone
    image, data = _campaign()
    worker = UserFactory(username="tina")
    _serve_picture(page, image, data)
    login(page, "tina", PASSWORD)
    _accept(page)
    items = page.locator(".outline-item")
    assert page.evaluate("document.documentElement.scrollWidth") <= 390

    for x, y in [*BOX, BOX[0]]:
        page.touchscreen.tap(*at(page, x, y))
    expect(items).to_have_count(1)
    page.fill("#outline-name-0", "box")

    # two fingers spread apart: the picture zooms in
    cdp = page.context.new_cdp_session(page)
    cx, cy = at(page, 200, 150)
    _touch(cdp, "touchStart", [(cx - 30, cy), (cx + 30, cy)])
    for step in range(1, 6):
        _touch(cdp, "touchMove", [(cx - 30 - 12 * step, cy), (cx + 30 + 12 * step, cy)])
    _touch(cdp, "touchEnd", [])
    zoom = int(page.locator("#outline-zoom").inner_text().split()[0])
    assert zoom > 150
    expect(items).to_have_count(1)  # a pinch adds no corner

    page.locator("#outline-fit").tap()
    for x, y in [*BALL, BALL[0]]:
        page.touchscreen.tap(*at(page, x, y))
    expect(items).to_have_count(2)

    # a finger drags corner 1 of the ball (280, 130) up to (280, 120)
    x0, y0 = at(page, 280, 130)
    x1, y1 = at(page, 280, 120)
    _touch(cdp, "touchStart", [(x0, y0)])
    for step in range(1, 5):
        _touch(cdp, "touchMove", [(x0, y0 + (y1 - y0) * step / 4)])
    _touch(cdp, "touchEnd", [])

    page.fill("#outline-name-1", "ball")
    page.locator("#outline-all-done").tap()
    page.screenshot(path=f"{SHOTS}/hits_outline_phone.png", full_page=True)
    page.locator("#hit-submit").tap()
    page.wait_for_url("**/hits/")

    got = _answer(worker)
    assert got["all_done"] is True
    assert [p["name"] for p in got["polygons"]] == ["box", "ball"]
    box, ball = (p["points"] for p in got["polygons"])
    tol = 2.0  # a phone pixel is more than a picture pixel here
    assert all(_close_to(p, q, tol) for p, q in zip(box, BOX, strict=True))
    assert _close_to(ball[0], (280, 120), tol)
    assert all(_close_to(p, q, tol) for p, q in zip(ball[1:], BALL[1:], strict=True))
    assert page.problems == []
