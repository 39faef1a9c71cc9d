"""The game page as a phone game, in Chromium: the board fits every width (it overflowed at
761-930 px), a tap in Inspect mode keeps the enlarged tile open (the same tap's click used
to close it), on a phone the boosters, Inspect and the messages sit under the board in view,
new images carry a badge, the player's XP moves while playing, "New game" asks first, and
the board can be played with the keyboard."""

from __future__ import annotations

import pytest

from tests.e2e.conftest import login
from tests.factories import PASSWORD, UserFactory, robot_with_token
from tests.tilegame.game_factories import playable_group, trained
from tilegame import engine

pytestmark = [pytest.mark.e2e, pytest.mark.django_db(transaction=True)]

PHONE = {"width": 390, "height": 844}


@pytest.fixture
def player(settings):
    settings.TILEGAME_START_LEVEL_CAP = 5
    robot, _ = robot_with_token(name="ui-robot")
    playable_group(robot, per_attribute=3, requests=2)
    trained(UserFactory(username="pia"), level=5)
    return "pia"


def _context(browser, live_server, viewport, touch=False):
    context = browser.new_context(
        base_url=live_server.url,
        viewport=viewport,
        has_touch=touch,
        is_mobile=touch,
        device_scale_factor=2 if touch else 1,
    )
    context.set_default_timeout(15000)
    return context


def _settle(page):
    """Send what waits and leave the page, so no request of the game is still running when
    the test's database is flushed (a move batch in flight held it up)."""
    page.evaluate("window.__game && window.__game.flush()")
    page.wait_for_function("!window.__game || window.__game.idle()", polling=100)
    page.goto("about:blank")


def _open(page, username):
    login(page, username, PASSWORD)
    page.goto("/play/")
    page.wait_for_function("window.__game && window.__game.idle() && window.__game.state")


def _box(page, selector):
    return page.locator(selector).bounding_box()


def _drag(page, cells):
    points = [page.evaluate(f"window.__game.cellCentre({c}, {r})") for c, r in cells]
    page.mouse.move(points[0]["x"], points[0]["y"])
    page.mouse.down()
    for point in points[1:]:
        page.mouse.move(point["x"], point["y"], steps=5)
    page.mouse.up()


def _touch_drag(cdp, page, cells):
    points = [page.evaluate(f"window.__game.cellCentre({c}, {r})") for c, r in cells]
    first = [{"x": points[0]["x"], "y": points[0]["y"], "id": 1}]
    cdp.send("Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": first})
    for p in points[1:]:
        cdp.send(
            "Input.dispatchTouchEvent",
            {"type": "touchMove", "touchPoints": [{"x": p["x"], "y": p["y"], "id": 1}]},
        )
    cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})


def _tap(page, col, row):
    point = page.evaluate(f"window.__game.cellCentre({col}, {row})")
    page.touchscreen.tap(point["x"], point["y"])


@pytest.mark.parametrize("width", [761, 800, 860, 930, 1024, 1100])
def test_the_board_never_overflows_its_column(browser, live_server, player, width):
    context = _context(browser, live_server, {"width": width, "height": 1000})
    page = context.new_page()
    _open(page, player)
    board = _box(page, "#board")
    col = _box(page, "#board-col")
    assert board["x"] >= col["x"] - 0.5
    assert board["x"] + board["width"] <= col["x"] + col["width"] + 0.5
    assert board["x"] + board["width"] <= width
    side = _box(page, ".game-side")
    overlaps_side = (
        side["y"] < board["y"] + board["height"] and side["x"] < board["x"] + board["width"]
    )
    assert not overlaps_side, "the side panel covers the board"
    _settle(page)
    context.close()


def test_a_tap_in_inspect_mode_keeps_the_enlarged_tile_open(browser, live_server, player):
    context = _context(browser, live_server, PHONE, touch=True)
    page = context.new_page()
    _open(page, player)
    page.tap("#inspect-toggle")
    opened = 0
    for col, row in [(0, 0), (3, 2), (7, 4), (5, 9), (2, 6), (6, 1)]:
        _tap(page, col, row)
        page.wait_for_selector("#inspector:not([hidden])")
        page.wait_for_timeout(150)  # the tap's own click arrives within a few ms
        assert page.is_visible("#inspector"), f"the tile at {col},{row} closed on its own tap"
        opened += 1
        page.tap("#inspector-close")
        page.wait_for_selector("#inspector", state="hidden")
    assert opened == 6
    # a tap on the backdrop (a new press) still closes it
    _tap(page, 1, 1)
    page.wait_for_selector("#inspector:not([hidden])")
    page.wait_for_timeout(300)
    card = _box(page, ".inspector-card")
    page.touchscreen.tap(card["x"] + card["width"] / 2, card["y"] - 8)
    page.wait_for_selector("#inspector", state="hidden")
    _settle(page)
    context.close()


def _in_view(box, viewport):
    return box["y"] >= 0 and box["y"] + box["height"] <= viewport["height"] + 0.5


def test_on_a_phone_board_boosters_inspect_and_messages_are_in_view_together(
    browser, live_server, player
):
    context = _context(browser, live_server, PHONE, touch=True)
    page = context.new_page()
    _open(page, player)
    page.locator("#hud").scroll_into_view_if_needed()
    page.evaluate(
        "window.scrollTo(0, document.querySelector('#hud').getBoundingClientRect().top + window.scrollY)"
    )
    for selector in ("#hud", "#board", "[data-booster=shuffle]", "#inspect-toggle", "#status"):
        assert _in_view(_box(page, selector), PHONE), f"{selector} is out of view"
    board = _box(page, "#board")
    assert board["width"] >= PHONE["width"] - 60  # the board fills the width
    controls = _box(page, "#controls")
    assert 0 <= controls["y"] - (board["y"] + board["height"]) <= 16  # directly under it
    # a wrong chain's message is seen while playing, the board stays in view after Shuffle
    chain = page.evaluate(
        """() => { const s = window.__game.state, codes = s.tiles;
        for (let a = 0; a < 80; a++) for (let b = 0; b < 80; b++) for (let c = 0; c < 80; c++) {
          const t = [a, b, c].map((i) => codes[s.board[i]]);
          if (a === b || b === c || a === c || t.some((x) => x < 0) || new Set(t).size === 1) continue;
          const cells = [a, b, c].map((i) => [i % 8, Math.floor(i / 8)]);
          const ok = cells.every((p, k) => k === 0 || Math.max(Math.abs(p[0] - cells[k-1][0]), Math.abs(p[1] - cells[k-1][1])) === 1);
          if (ok) return cells; }
        return null; }"""
    )
    assert chain is not None
    errors = page.evaluate("window.__game.state.errors")
    _touch_drag(context.new_cdp_session(page), page, chain)
    page.wait_for_function(f"window.__game.state.errors > {errors}")
    assert "Not a match" in page.inner_text("#status"), (
        chain,
        page.evaluate("window.__game.state.errors"),
    )
    assert _in_view(_box(page, "#status"), PHONE)
    assert page.is_enabled("[data-booster=shuffle]")
    page.locator("[data-booster=shuffle]").click()
    page.wait_for_function("window.__game.state.used.shuffle === 1", polling=100)
    assert page.inner_text("#status").startswith("Shuffled"), page.inner_text("#status")
    assert _in_view(_box(page, "#board"), PHONE)
    _settle(page)
    context.close()


def test_new_images_carry_a_badge_on_the_board(page, player):
    _open(page, player)
    cells = page.evaluate("window.__game.unknownCells()")
    assert cells, "a level-5 board holds new images"
    # the badge: a disc of #1b5fd1 in the tile's top-right corner; known tiles have none
    badge_pixels = """(i) => { const c = document.querySelector('#board'), g = c.getContext('2d');
        const cell = c.width / 8, x0 = (i % 8 + 0.7) * cell, y0 = Math.floor(i / 8) * cell;
        const d = g.getImageData(Math.round(x0), Math.round(y0), Math.round(0.3 * cell), Math.round(0.3 * cell)).data;
        let n = 0;
        for (let k = 0; k < d.length; k += 4)
          if (Math.abs(d[k] - 27) < 20 && Math.abs(d[k+1] - 95) < 20 && Math.abs(d[k+2] - 209) < 20) n++;
        return n; }"""
    page.wait_for_timeout(400)  # the board's fade-in
    for cell in cells:
        assert page.evaluate(f"({badge_pixels})({cell})") > 20, f"no badge on new image {cell}"
    known = [i for i in range(80) if i not in cells][:10]
    assert all(page.evaluate(f"({badge_pixels})({i})") == 0 for i in known)
    assert "?" in page.inner_text("#board-help")
    _settle(page)


def test_the_players_xp_moves_while_playing(page, player):
    _open(page, player)
    before = int(page.inner_text("#player-xp"))
    for _ in range(3):
        score = page.evaluate("window.__game.state.score")
        _drag(page, page.evaluate("window.__game.knownChains()[0]"))
        page.wait_for_function(f"window.__game.state.score > {score}")
    page.evaluate("window.__game.flush()")
    page.wait_for_function("window.__game.idle()")
    page.wait_for_function(f"Number(document.querySelector('#player-xp').textContent) > {before}")
    assert "player level" in page.inner_text("#player-record")
    assert page.inner_text(".hud-item .hud-label") == "GAME LEVEL"  # the game's, named apart
    _settle(page)


def test_new_game_asks_before_ending_a_running_game(page, player):
    _open(page, player)
    session = page.evaluate("window.__game.sessionId")
    _drag(page, page.evaluate("window.__game.knownChains()[0]"))
    page.click("#new-game")
    page.wait_for_selector("#overlay:not([hidden])")
    assert page.inner_text("#overlay-title") == "End this game?"
    page.click("#overlay-cancel")
    page.wait_for_selector("#overlay", state="hidden")
    assert page.evaluate("window.__game.sessionId") == session
    page.click("#new-game")
    page.click("#overlay-button")
    page.wait_for_function(f"window.__game.sessionId && window.__game.sessionId !== {session}")
    # the Inspect toggle is no longer beside it
    inspect, new = _box(page, "#inspect-toggle"), _box(page, "#new-game")
    assert abs(inspect["y"] - new["y"]) > 40 or abs(inspect["x"] - new["x"]) > 300
    _settle(page)


def test_the_board_can_be_played_with_the_keyboard(page, player):
    _open(page, player)
    chain = page.evaluate("window.__game.knownChains()[0]")
    page.focus("#board")
    score = page.evaluate("window.__game.state.score")
    position = [0, 0]
    for k, (col, row) in enumerate(chain):
        while position[0] < col:
            page.keyboard.press("ArrowRight")
            position[0] += 1
        while position[0] > col:
            page.keyboard.press("ArrowLeft")
            position[0] -= 1
        while position[1] < row:
            page.keyboard.press("ArrowDown")
            position[1] += 1
        while position[1] > row:
            page.keyboard.press("ArrowUp")
            position[1] -= 1
        page.keyboard.press("Space")
        assert len(page.evaluate("window.__game.chain")) == k + 1
    assert "chain" in page.inner_text("#board-cursor")
    page.keyboard.press("Enter")  # on the chain's last tile: play it
    page.wait_for_function(f"window.__game.state.score > {score}")
    # Escape cancels a chain being built
    page.keyboard.press("Space")
    assert len(page.evaluate("window.__game.chain")) == 1
    page.keyboard.press("Escape")
    assert page.evaluate("window.__game.chain") == []
    _settle(page)


def test_a_level_played_by_touch_on_a_phone(browser, live_server, settings):
    settings.TILEGAME_START_LEVEL_CAP = 5
    robot, _ = robot_with_token(name="touch-robot")
    playable_group(robot, per_attribute=3, requests=2)
    UserFactory(username="tess")  # a new player: level 1, the training level
    context = _context(browser, live_server, PHONE, touch=True)
    page = context.new_page()
    _open(page, "tess")
    target = engine.level_info(1)["target"]
    page.evaluate(
        "window.scrollTo(0, document.querySelector('#hud').getBoundingClientRect().top + window.scrollY)"
    )
    cdp = context.new_cdp_session(page)
    while page.evaluate("window.__game.state.phase") == engine.PLAYING:
        chain = page.evaluate("window.__game.validChains(1)[0]")
        score = page.evaluate("window.__game.state.score")
        _touch_drag(cdp, page, chain)
        page.wait_for_function(f"window.__game.state.score > {score}")
        for selector in ("#board", "#inspect-toggle", "[data-booster=shuffle]", "#status"):
            assert _in_view(_box(page, selector), PHONE), selector
    assert page.evaluate("window.__game.state.score") >= target
    page.wait_for_selector("#overlay:not([hidden])")
    assert "cleared" in page.inner_text("#overlay-title")
    assert page.evaluate("document.activeElement.id") == "overlay-button"  # focused
    assert "images labelled" in page.inner_text("#overlay-figures").lower()
    _settle(page)
    context.close()
