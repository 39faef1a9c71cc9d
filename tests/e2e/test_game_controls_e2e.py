"""The game's controls in Chromium: a booster says what it did (the remove instruction used
to stay on screen), Escape closes the enlarged tile and leaves the inspect mode."""

from __future__ import annotations

import pytest

from tests.e2e.conftest import login
from tests.factories import PASSWORD, UserFactory, robot_with_token
from tests.tilegame.game_factories import playable_group, trained

pytestmark = [pytest.mark.e2e, pytest.mark.django_db(transaction=True)]


def _drag(page, cells) -> None:
    points = [page.evaluate(f"window.__game.cellCentre({c}, {r})") for c, r in cells]
    page.mouse.move(points[0]["x"], points[0]["y"])
    page.mouse.down()
    for point in points[1:]:
        page.mouse.move(point["x"], point["y"], steps=5)
    page.mouse.up()


def _click_cell(page, col: int, row: int) -> None:
    point = page.evaluate(f"window.__game.cellCentre({col}, {row})")
    page.mouse.click(point["x"], point["y"])


@pytest.fixture
def level5(page, settings):
    settings.TILEGAME_START_LEVEL_CAP = 5
    robot, _ = robot_with_token(name="e2e-robot")
    playable_group(robot, per_attribute=3, requests=2)
    trained(UserFactory(username="booster"), level=5)  # every booster is unlocked
    login(page, "booster", PASSWORD)
    page.goto("/play/")
    page.wait_for_function("window.__game && window.__game.idle()")
    assert page.evaluate("window.__game.state.level") == 5
    return page


def test_the_remove_booster_says_what_it_did_and_the_server_agrees(level5):
    page = level5
    assert page.is_disabled("[data-booster=remove]")  # costs points: none yet
    _drag(page, page.evaluate("window.__game.knownChains()[0]"))
    page.wait_for_function("window.__game.state.score >= 20")
    page.click("[data-booster=remove]")
    assert "Tap a tile" in page.inner_text("#status")
    before = page.evaluate("window.__game.state.board.slice()")
    _click_cell(page, 3, 5)
    after = page.evaluate("window.__game.state.board.slice()")
    assert after != before
    assert page.inner_text("#status") == "Removed every tile of that type."
    page.evaluate("window.__game.flush()")
    page.wait_for_function("window.__game.idle()")
    assert page.evaluate("window.__game.verifiedTotal") == page.evaluate(
        "window.__game.state.total"
    )


def test_escape_closes_the_enlarged_tile_then_the_inspect_mode(level5):
    page = level5
    page.click("#inspect-toggle")
    assert page.get_attribute("#inspect-toggle", "aria-pressed") == "true"
    _click_cell(page, 2, 2)
    page.wait_for_selector("#inspector:not([hidden])")
    page.keyboard.press("Escape")
    page.wait_for_selector("#inspector", state="hidden")
    assert page.get_attribute("#inspect-toggle", "aria-pressed") == "true"
    page.keyboard.press("Escape")
    assert page.get_attribute("#inspect-toggle", "aria-pressed") == "false"
