"""The leaderboard and the player's record (API, pages, profile section)."""

from __future__ import annotations

import pytest
from rest_framework.test import APIClient

from tests.factories import UserFactory
from tests.tilegame.game_factories import Player, playable_group
from tilegame import engine
from tilegame.models import PlayerStats

pytestmark = pytest.mark.django_db


def _stats(username: str, display: str, xp: int, total: int, level: int = 1) -> PlayerStats:
    user = UserFactory(username=username)
    user.profile.display_name = display
    user.profile.save()
    return PlayerStats.objects.create(
        player=user, xp=xp, total_score=total, level=level, games=1, best_score=total
    )


def test_players_are_ranked_by_xp_then_total_score_with_display_names(worker_client):
    _stats("bo", "Bo", xp=500, total=400)
    _stats("cy", "Cy", xp=900, total=100)
    _stats("di", "Di", xp=500, total=450)
    PlayerStats.objects.create(player=UserFactory(username="never"), games=0)
    data = worker_client.get("/api/v1/game/leaderboard/").json()
    rows = data["results"]
    assert [(r["rank"], r["display_name"]) for r in rows] == [(1, "Cy"), (2, "Di"), (3, "Bo")]
    assert rows[0]["xp"] == 900 and rows[1]["total_score"] == 450
    assert data["count"] == 3
    assert "username" not in rows[0] and "player" not in rows[0]
    page2 = worker_client.get("/api/v1/game/leaderboard/?page_size=2&page=2").json()["results"]
    assert [(r["rank"], r["display_name"]) for r in page2] == [(3, "Bo")]


def test_the_player_record_shows_level_xp_and_unlocked_boosters(worker_client, worker):
    data = worker_client.get("/api/v1/game/player/").json()
    assert data["level"] == 1 and data["xp"] == 0 and data["boosters"] == {}
    assert data["rank"] is None
    PlayerStats.objects.create(player=worker, level=5, xp=1234, games=3)
    data = worker_client.get("/api/v1/game/player/").json()
    assert data["boosters"] == engine.level_info(5)["boosters"]
    assert set(data["boosters"]) == {"shuffle", "reload", "remove"}
    assert data["xp"] == 1234 and data["rank"] == 1 and data["next_start_level"] == 3


def test_playing_puts_the_player_on_the_board(worker_client, worker, robot):
    playable_group(robot[0])
    player = Player.start(worker_client)
    player.play_known(2)
    assert player.submit().status_code == 200
    rows = worker_client.get("/api/v1/game/leaderboard/").json()["results"]
    assert rows[0]["display_name"] == worker.profile.name
    assert rows[0]["xp"] > 0 and rows[0]["total_score"] == player.state.total


def test_the_pages_need_a_login(client, worker):
    for url in ("/play/", "/leaderboard/"):
        response = client.get(url)
        assert response.status_code == 302 and "/accounts/login/" in response["Location"]
    client.force_login(worker)
    assert client.get("/play/").status_code == 200
    assert client.get("/leaderboard/").status_code == 200


def test_the_leaderboard_page_lists_players(client, worker):
    _stats("bo", "Bo the Brave", xp=70, total=60)
    client.force_login(worker)
    page = client.get("/leaderboard/").content.decode()
    assert "Bo the Brave" in page and "70" in page


def test_the_play_page_loads_the_engine_module(client, worker):
    client.force_login(worker)
    page = client.get("/play/").content.decode()
    assert "tilegame/play.js" in page and 'type="module"' in page
    assert 'id="board"' in page


def test_the_profile_section_shows_level_xp_and_boosters(client, worker):
    from django.template.loader import render_to_string

    from tilegame.views import profile_section

    fresh = profile_section(worker)["context"]  # never played: level 1, nothing unlocked
    assert (fresh["level"], fresh["xp"], fresh["boosters"], fresh["rank"]) == (1, 0, {}, None)
    assert "none yet" in render_to_string("tilegame/profile_section.html", {"data": fresh})
    PlayerStats.objects.create(player=worker, level=4, xp=321, games=2)
    section = profile_section(worker)
    assert section["title"] == "Tile game"
    assert section["context"]["xp"] == 321
    assert set(section["context"]["boosters"]) == {"shuffle", "reload"}
    html = render_to_string(section["template"], {"data": section["context"]})
    assert "321" in html and "shuffle" in html and "reload" in html


def test_strangers_to_the_api_are_refused(anon_client, robot_api):
    assert anon_client.get("/api/v1/game/leaderboard/").status_code in (401, 403)
    assert robot_api.get("/api/v1/game/leaderboard/").status_code == 403
    other = APIClient()
    assert other.get("/api/v1/game/player/").status_code in (401, 403)
