"""Platform admins inspect game sessions, refusals and players' reliability in the admin;
requesters do not (players' game records are not a robot's objects; see core.tenancy)."""

import re

import pytest
from django.test import Client

from crowdplatform.accounts.services import requester_create
from tilegame.models import PlayerStats

pytestmark = pytest.mark.django_db


@pytest.fixture
def requester_browser():
    """A platform admin (superuser) in the admin."""
    from django.contrib.auth import get_user_model

    browser = Client()
    admin_user = get_user_model().objects.create_superuser("root", "", "correct-Horse-battery-7")
    browser.force_login(admin_user)
    return browser


def test_platform_admin_sees_player_stats_and_honeypot_pages(requester_browser, worker):
    PlayerStats.objects.create(player=worker, xp=420, level=3, honeypot_seen=4, honeypot_correct=3)
    page = requester_browser.get("/admin/tilegame/playerstats/")
    assert page.status_code == 200
    assert b"alice" in page.content and b"420" in page.content
    assert requester_browser.get("/admin/tilegame/honeypotresult/").status_code == 200
    assert requester_browser.get("/admin/tilegame/gamesession/").status_code == 200


def test_a_requester_does_not_see_players_game_records(worker):
    PlayerStats.objects.create(player=worker, xp=420)
    browser = Client()
    browser.force_login(requester_create(username="req", password="correct-Horse-battery-7"))
    for page in ("playerstats", "honeypotresult", "gamesession"):
        assert browser.get(f"/admin/tilegame/{page}/").status_code == 403, page
    index = browser.get("/admin/").content.decode()
    links = set(re.findall(r"/admin/tilegame/(\w+)/", index))
    assert links == {"honeypotpool"}  # the groups' honeypot pools, nothing of players


def test_the_admin_warns_when_a_groups_honeypot_pool_is_too_small(robot):
    """A requester sees each group's pool, and a warning where sessions would get fewer
    honeypots than they should."""
    from tests.labels.factories import ground_truth, platform_group

    thin = platform_group("thin", (("a", ""), ("b", "")))
    for name in ("a", "b"):
        ground_truth(thin, name)  # one image each: nothing can be held back
    rich = platform_group("rich", (("a", ""), ("b", "")))
    for name in ("a", "b"):
        for _ in range(4):
            ground_truth(rich, name)
    from tilegame.services import honeypot_pool_fill

    assert honeypot_pool_fill(rich) == 2 and honeypot_pool_fill(thin) == 0
    browser = Client()
    browser.force_login(requester_create(username="req", password="correct-Horse-battery-7"))
    page = browser.get("/admin/tilegame/honeypotpool/")
    assert page.status_code == 200
    text = page.content.decode()
    assert "Honeypot pool of &#x27;thin&#x27; is too small" in text
    assert "0 held-back images, sessions need 2" in text
    assert "pool of &#x27;rich&#x27;" not in text
    assert "a: 1/4" in text


def test_worker_is_kept_out_of_the_game_admin(worker_client):
    response = worker_client.get("/admin/tilegame/playerstats/")
    assert response.status_code == 302


def test_session_page_shows_the_verified_state_and_refusals(requester_browser, worker_client):
    from tests.tilegame.game_factories import Player, playable_group
    from tilegame import engine

    playable_group()
    player = Player.start(worker_client)
    chain = player.chain_with(None)
    player.do({"type": "chain", "cells": chain})

    body = {"seed": player.seed, "start": 0, "actions": player.actions}
    body["digest"] = engine.digest(player.state)
    assert (
        worker_client.post(
            f"/api/v1/game/sessions/{player.id}/moves/", body, format="json"
        ).status_code
        == 200
    )
    bad = {"seed": player.seed + 1, "start": 1, "actions": [], "digest": body["digest"]}
    worker_client.post(f"/api/v1/game/sessions/{player.id}/moves/", bad, format="json")
    page = requester_browser.get(f"/admin/tilegame/gamesession/{player.id}/change/")
    assert page.status_code == 200
    text = page.content.decode()
    assert "Actions verified" in text
    assert "wrong_seed" in text  # the refused batch is listed with its reason
