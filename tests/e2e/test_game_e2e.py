"""The tile game in Chromium: log in, open /play/, drag real chains over the canvas, clear
a level, and see that the score on the page is the score the server verified."""

from __future__ import annotations

import pytest

from tests.e2e.conftest import login
from tests.factories import PASSWORD, UserFactory, robot_with_token
from tests.tilegame.game_factories import playable_group
from tilegame import engine
from tilegame.models import GameSession, MoveBatch

pytestmark = [pytest.mark.e2e, pytest.mark.django_db(transaction=True)]


def _drag(page, cells) -> None:
    """Press on the first tile, move through the others' centres, release."""
    points = [page.evaluate(f"window.__game.cellCentre({c}, {r})") for c, r in cells]
    page.mouse.move(points[0]["x"], points[0]["y"])
    page.mouse.down()
    for point in points[1:]:
        page.mouse.move(point["x"], point["y"], steps=5)
    page.mouse.up()


def _number(page, selector: str) -> int:
    return int(page.inner_text(selector).split()[0])


def _wait_idle(page) -> None:
    page.evaluate("window.__game.flush()")
    page.wait_for_function("window.__game.idle()")


def test_a_player_clears_a_level_by_dragging_and_the_server_agrees(page):
    robot, _ = robot_with_token(name="e2e-robot")
    playable_group(robot, per_attribute=3, requests=2)
    UserFactory(username="gamer")
    login(page, "gamer", PASSWORD)
    page.goto("/play/")
    page.wait_for_function("window.__game && window.__game.idle()")
    session_id = page.evaluate("window.__game.sessionId")
    assert page.inner_text("#hud-level").startswith("1")
    assert _number(page, "#hud-target") == engine.level_info(1)["target"]
    assert page.locator("#attributes li").count() == 3

    # one wrong chain: the page shows one error fewer left
    errors_left = _number(page, "#hud-errors")
    mixed = page.evaluate(
        """() => {
          const s = window.__game.state, codes = s.tiles;
          for (let m = 0; m < 80; m++) for (let a = 0; a < 80; a++) for (let b = 0; b < 80; b++) {
            const adj = (x, y) => x !== y && Math.max(Math.abs(x % 8 - y % 8),
                                   Math.abs(Math.floor(x / 8) - Math.floor(y / 8))) === 1;
            if (!adj(a, m) || !adj(m, b) || a === b) continue;
            const t = [a, m, b].map((i) => codes[s.board[i]]);
            if (new Set(t).size > 1) return [a, m, b].map((i) => [i % 8, Math.floor(i / 8)]);
          }
          return null;
        }"""
    )
    _drag(page, mixed)
    page.wait_for_function(
        f"Number(document.querySelector('#hud-errors').textContent) === {errors_left - 1}"
    )

    # clearing chains found by the page's own engine, drawn with the mouse
    drawn = 1
    while page.evaluate("window.__game.state.phase") == engine.PLAYING:
        before = page.evaluate("window.__game.state.score")
        chain = page.evaluate("window.__game.validChains(1)[0]")
        _drag(page, chain)
        drawn += 1
        page.wait_for_function(f"window.__game.state.score > {before}")
        page.wait_for_timeout(120)
        assert drawn < 40
    page.wait_for_selector("#overlay:not([hidden])")
    assert "Level 1 cleared" in page.inner_text("#overlay-title")
    _wait_idle(page)

    shown_score = _number(page, "#hud-score")
    shown_total = _number(page, "#hud-total")
    verified = _number(page, "#hud-verified")
    play = GameSession.objects.get(pk=session_id)
    assert play.actions_verified == drawn
    assert play.phase == engine.CLEARED and play.level == 1
    assert shown_score == play.score >= engine.level_info(1)["target"]
    assert shown_total == verified == play.total
    assert play.errors == 1
    assert play.digest == page.evaluate(
        "(async () => (await import(document.getElementById('game').dataset.engine))"
        ".digest(window.__game.state))()"
    )
    api = page.request.get(f"/api/v1/game/sessions/{session_id}/").json()
    assert api["total"] == shown_total and api["actions_verified"] == drawn

    # the next level starts on the page and on the server
    page.click("#overlay-button")
    page.wait_for_function("window.__game.state.level === 2")
    _wait_idle(page)
    assert page.inner_text("#hud-level").startswith("2")
    play.refresh_from_db()
    assert play.level == 2 and play.phase == engine.PLAYING and play.score == 0
    assert MoveBatch.objects.filter(session_id=session_id).count() >= 2


def test_a_refused_batch_makes_the_page_resync_to_the_verified_state(page):
    robot, _ = robot_with_token(name="e2e-robot")
    playable_group(robot, per_attribute=3, requests=2)
    UserFactory(username="gamer")
    login(page, "gamer", PASSWORD)
    page.goto("/play/")
    page.wait_for_function("window.__game && window.__game.idle()")
    session_id = page.evaluate("window.__game.sessionId")
    _drag(page, page.evaluate("window.__game.validChains(1)[0]"))
    _wait_idle(page)
    verified_total = GameSession.objects.get(pk=session_id).total
    # a cheat edits the page's state: the next batch's digest is not the server's replay
    page.evaluate(
        "window.__game.state.score += 1000; window.__game.state.total += 1000;"
    )  # a tampered local state
    _drag(page, page.evaluate("window.__game.validChains(1)[0]"))
    page.evaluate("window.__game.flush()")
    page.wait_for_function("document.querySelector('#status').textContent.includes('restored')")
    assert _number(page, "#hud-total") == verified_total
    assert GameSession.objects.get(pk=session_id).refusals == 1
    assert GameSession.objects.get(pk=session_id).total == verified_total


def test_the_page_sends_no_more_than_the_move_budget_and_waits_for_it(page, settings):
    """A budget of 3 actions refilled at 2 per second: eight quick chains go out in
    batches the bucket holds (a batch's digest is the page's state after it), none is
    refused and nothing is lost."""
    settings.TILEGAME_ACTION_BURST = 3
    settings.TILEGAME_ACTIONS_PER_SECOND = 2
    robot, _ = robot_with_token(name="e2e-robot")
    playable_group(robot, per_attribute=3, requests=2)
    UserFactory(username="gamer")
    login(page, "gamer", PASSWORD)
    page.goto("/play/")
    page.wait_for_function("window.__game && window.__game.idle()")
    session_id = page.evaluate("window.__game.sessionId")
    drawn = 0
    while drawn < 8 and page.evaluate("window.__game.state.phase") == engine.PLAYING:
        before = page.evaluate("window.__game.state.moves")
        _drag(page, page.evaluate("window.__game.validChains(1)[0]"))
        page.wait_for_function(f"window.__game.state.moves > {before}")
        drawn += 1
    _wait_idle(page)
    play = GameSession.objects.get(pk=session_id)
    assert play.actions_verified == drawn and play.refusals == 0
    assert MoveBatch.objects.filter(session_id=session_id).count() >= 3
    assert max(len(b.actions) for b in MoveBatch.objects.filter(session_id=session_id)) <= 3
    assert play.digest == page.evaluate(
        "(async () => (await import(document.getElementById('game').dataset.engine))"
        ".digest(window.__game.state))()"
    )
