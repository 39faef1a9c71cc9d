"""The group and grade kinds in Chromium, on a desktop and on a phone-sized touch screen: a
worker sorts 20 object crops into bins (dragging with the mouse or a finger, tapping,
and with the keyboard), and grades a set of 4 side by side."""

from __future__ import annotations

import io
import random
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
from hits.services.grading import grading_campaign_create
from tests.e2e.conftest import login
from tests.factories import PASSWORD, RobotClientFactory, UserFactory

expect = pytest.importorskip("playwright.sync_api").expect

pytestmark = [pytest.mark.e2e, pytest.mark.django_db(transaction=True)]

SHOTS = tempfile.gettempdir()  # screenshots for a human look; nothing asserts on them
N_CROPS = 20
COLOURS = [(214, 69, 65), (59, 111, 214), (58, 157, 93), (242, 194, 48)]


def object_of(i: int) -> int:
    """Crop i shows object i % 4: the tray mixes the objects."""
    return i % 4


def crop_png(i: int, rng: random.Random) -> bytes:
    """A masked object on a neutral background: object k is a shape of its own colour,
    drawn at a slightly different size and place in every crop."""
    img = PILImage.new("RGB", (96, 96), (236, 238, 242))
    draw = ImageDraw.Draw(img)
    k = object_of(i)
    s = rng.randint(26, 36)
    cx, cy = 48 + rng.randint(-6, 6), 48 + rng.randint(-6, 6)
    box = (cx - s, cy - s, cx + s, cy + s)
    if k == 0:
        draw.ellipse(box, fill=COLOURS[k])
    elif k == 1:
        draw.rectangle(box, fill=COLOURS[k])
    elif k == 2:
        draw.polygon([(cx, cy - s), (cx + s, cy + s), (cx - s, cy + s)], fill=COLOURS[k])
    else:
        draw.rectangle((cx - s, cy - s // 3, cx + s, cy + s // 3), fill=COLOURS[k])
        draw.rectangle((cx - s // 3, cy - s, cx + s // 3, cy + s), fill=COLOURS[k])
    img.putpixel((i, 0), (0, 0, 0))  # every crop distinct bytes
    out = io.BytesIO()
    img.save(out, format="PNG")
    return out.getvalue()


@pytest.fixture
def serve_test_media(settings, monkeypatch):
    """The /media/ route captured MEDIA_ROOT when the URLconf was imported; point it at this
    test's media folder (where image_store writes)."""
    from django.urls import get_resolver

    for pattern in get_resolver().url_patterns:
        if "document_root" in getattr(pattern, "default_args", {}):
            monkeypatch.setitem(pattern.default_args, "document_root", str(settings.MEDIA_ROOT))


def _campaigns():
    requester = requester_create(username="rita", password=PASSWORD)
    robot = RobotClientFactory(owner=requester)  # the crops are the robot's images
    rng = random.Random(11)
    crops = []
    for i in range(N_CROPS):
        image, _ = image_store(upload=crop_png(i, rng), client=robot)
        crops.append({"id": f"mask:{image.pk}", "image_id": image.pk})
    common = {
        "reward": Decimal("0.10"),
        "assignments_per_hit": 1,
        "assignment_duration": timedelta(minutes=30),
        "lifetime": timedelta(days=3),
        "auto_approval_delay": timedelta(days=3),
        "owner_user": requester,
        "publish": True,
    }
    campaign_create(
        kind="group",
        title="Sort the objects",
        config={},
        items=[HitItem(payload={"crops": crops})],
        **common,
    )
    grid = [0] * 81
    for c in (72, 73, 74, 63, 64, 65, 54):
        grid[c] = 1
    items = [
        {"id": "model:a", "kind": "image", "image_id": crops[0]["image_id"]},
        {"id": "model:b", "kind": "animation", "image_id": crops[1]["image_id"]},
        {"id": "model:c", "kind": "image", "image_id": crops[2]["image_id"]},
        {"id": "model:d", "kind": "grid", "grid": grid},
    ]
    grading_campaign_create(items=items, repeats=1, seed=0, title="Grade the models", **common)
    truth: dict[int, list[str]] = {}
    for i, crop in enumerate(crops):
        truth.setdefault(object_of(i), []).append(crop["id"])
    return crops, sorted(sorted(b) for b in truth.values())


def _accept(page, title, kind):
    page.goto("/hits/")
    offer = page.locator("article.hit-offer", has_text=title)
    offer.get_by_role("button", name="Accept & work").click()
    page.wait_for_selector(f"#{kind}-kind[data-ready='1']")


def crop(page, i):
    return page.locator(f"#group-crop-{i}")


def bin_(page, n):
    return page.locator(".group-bin").nth(n - 1)


def frame(page, source, target):
    """Scroll so that both are on screen (around the middle) and return their centres."""
    page.evaluate(
        """([s, t]) => {
          const a = s.getBoundingClientRect(), b = t.getBoundingClientRect();
          const top = Math.min(a.top, b.top) + scrollY, bottom = Math.max(a.bottom, b.bottom) + scrollY;
          window.scrollTo(0, (top + bottom) / 2 - innerHeight / 2);
        }""",
        [source.element_handle(), target.element_handle()],
    )
    out = []
    for loc in (source, target):
        box = loc.bounding_box()
        out += [box["x"] + box["width"] / 2, box["y"] + box["height"] / 2]
    return out


def mouse_drag(page, source, target):
    x0, y0, x1, y1 = frame(page, source, target)
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move(x1, y1, steps=6)
    page.mouse.up()


def touch_drag(page, source, target):
    """A finger drag through the DevTools protocol (touch events become pointer events)."""
    x0, y0, x1, y1 = frame(page, source, target)
    cdp = page.context.new_cdp_session(page)
    send = cdp.send
    send("Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": [{"x": x0, "y": y0}]})
    for t in range(1, 7):
        x, y = x0 + (x1 - x0) * t / 6, y0 + (y1 - y0) * t / 6
        send("Input.dispatchTouchEvent", {"type": "touchMove", "touchPoints": [{"x": x, "y": y}]})
    send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})
    cdp.detach()


def _sort_crops(page, *, touch: bool):
    """Object 0 by dragging, 1 by tap-select then tap a bin, 2 by number keys, 3 by arrows."""
    expect(page.locator(".group-crop")).to_have_count(N_CROPS)
    first = page.locator(".group-crop img").first.get_attribute("src")
    assert page.request.get(first).status == 200, f"{first} is served by the images app"
    page.wait_for_function(
        "[...document.querySelectorAll('.group-crop img')].every(i => i.complete && i.naturalWidth > 0)"
    )
    tap = (lambda loc: loc.tap()) if touch else (lambda loc: loc.click())
    drag = (lambda s, t: touch_drag(page, s, t)) if touch else (lambda s, t: mouse_drag(page, s, t))

    # object 0 (crops 0, 4, 8, ...): the first dragged onto "New bin", the rest onto bin 1
    drag(crop(page, 0), page.locator("#group-new"))
    expect(page.locator(".group-bin")).to_have_count(1)
    for i in (4, 8, 12, 16):
        drag(crop(page, i), bin_(page, 1).locator("header"))
    expect(bin_(page, 1).locator(".group-crop")).to_have_count(5)

    # object 1: tap to select five crops, then "New bin"
    for i in (1, 5, 9, 13, 17):
        tap(crop(page, i))
    assert crop(page, 9).get_attribute("aria-pressed") == "true"
    tap(page.locator("#group-new"))
    expect(bin_(page, 2).locator(".group-crop")).to_have_count(5)
    assert crop(page, 9).get_attribute("aria-pressed") == "false"

    # Space selects a focused crop (and unselects it)
    crop(page, 2).focus()
    page.keyboard.press("Space")
    assert crop(page, 2).get_attribute("aria-pressed") == "true"
    page.keyboard.press("Space")
    assert crop(page, 2).get_attribute("aria-pressed") == "false"

    # object 2 with number keys: 3 makes bin 3, then 3 puts the others there
    for i in (2, 6, 10, 14, 18):
        crop(page, i).focus()
        page.keyboard.press("3")
    expect(bin_(page, 3).locator(".group-crop")).to_have_count(5)
    assert "in bin 3" in crop(page, 18).get_attribute("aria-label")

    # object 3 with arrows and Enter: from the tray, ArrowLeft reaches "New bin"
    crop(page, 3).focus()
    page.keyboard.press("ArrowLeft")
    expect(page.locator("#group-new.key-target")).to_have_count(1)
    page.keyboard.press("Enter")
    expect(page.locator(".group-bin")).to_have_count(4)
    for i in (7, 11, 15):
        crop(page, i).focus()
        page.keyboard.press("ArrowRight")  # tray -> bin 1 ... the arrows cycle
        for _ in range(3):
            page.keyboard.press("ArrowRight")
        assert "bin 4" in page.locator("#group-status").inner_text()
        page.keyboard.press("Enter")
    expect(bin_(page, 4).locator(".group-crop")).to_have_count(4)

    # one crop left in the tray: submit is stopped in the page
    page.click("#hit-submit")
    assert "1 still in the tray" in page.locator("#group-message").inner_text()
    # a wrong move, undone: crop 19 to bin 1 and back to the tray with 0, then into bin 4
    crop(page, 19).focus()
    page.keyboard.press("1")
    expect(bin_(page, 1).locator(".group-crop")).to_have_count(6)
    page.keyboard.press("0")
    expect(page.locator("#group-tray-count")).to_have_text("1")
    drag(crop(page, 19), bin_(page, 4).locator("header"))
    expect(page.locator("#group-tray-count")).to_have_text("0")


def _grade_set(page, *, touch: bool):
    tap = (lambda loc: loc.tap()) if touch else (lambda loc: loc.click())
    assert (
        "The better-looking one must score higher."
        in page.locator(".kind-instructions").inner_text()
    )
    expect(page.locator(".grade-item")).to_have_count(4)
    expect(page.locator(".grade-grid .grid-cell")).to_have_count(81)
    expect(page.locator(".grade-media img")).to_have_count(3)
    page.wait_for_function(
        "[...document.querySelectorAll('.grade-media img')].every(i => i.complete && i.naturalWidth > 0)"
    )
    # all four a 5: the first submit reminds the worker, nothing is sent
    for n in range(1, 5):
        tap(page.locator(f"label[for='grade-{n - 1}-5']"))
    page.click("#hit-submit")
    assert "must score higher" in page.locator("#grade-message").inner_text()
    ids = page.evaluate(
        "JSON.parse(document.getElementById('grade-items').textContent).map(i => i.id)"
    )
    wanted = {"model:a": 9, "model:b": 3, "model:c": 5, "model:d": 7}
    for n, item_id in enumerate(ids):
        tap(page.locator(f"label[for='grade-{n}-{wanted[item_id]}']"))
    expect(page.locator(".grade-item").nth(0).locator(".grade-value")).to_have_text(
        f"{wanted[ids[0]]} / 10"
    )
    return wanted


@pytest.mark.parametrize("device", ["desktop", "phone"])
def test_worker_sorts_twenty_crops_into_bins_and_grades_a_set_of_four(
    browser, live_server, serve_test_media, device
):
    crops, truth = _campaigns()
    worker = UserFactory(username="gina")
    phone = device == "phone"
    options = (
        {"viewport": {"width": 390, "height": 844}, "has_touch": True, "is_mobile": True}
        if phone
        else {"viewport": {"width": 1280, "height": 900}}
    )
    context = browser.new_context(base_url=live_server.url, **options)
    context.set_default_timeout(15000)
    page = context.new_page()
    try:
        login(page, "gina", PASSWORD)
        _accept(page, "Sort the objects", "group")
        _sort_crops(page, touch=phone)
        page.screenshot(path=f"{SHOTS}/hits_group_{device}.png", full_page=True)
        page.click("#hit-submit")
        page.wait_for_url("**/hits/")
        answer = Assignment.objects.get(worker=worker, hit__campaign__kind="group").answer
        assert sorted(sorted(b) for b in answer["bins"]) == truth

        _accept(page, "Grade the models", "grade")
        wanted = _grade_set(page, touch=phone)
        page.screenshot(path=f"{SHOTS}/hits_grade_{device}.png", full_page=True)
        page.click("#hit-submit")
        page.wait_for_url("**/hits/")
        graded = Assignment.objects.get(worker=worker, hit__campaign__kind="grade")
        assert graded.status == "submitted" and graded.answer == {"grades": wanted}
    finally:
        context.close()
