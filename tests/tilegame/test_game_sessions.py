"""Game sessions as a player's browser creates and reads them; who may not."""

from __future__ import annotations

import io
import json

import pytest
from django.core.files.storage import default_storage
from PIL import Image as PILImage
from rest_framework.test import APIClient

from crowdplatform.labels.models import Label
from tests.labels.factories import platform_group
from tests.tilegame.game_factories import Player, trained
from tilegame import engine
from tilegame.models import GameSession, PlayerStats, SessionTile

pytestmark = [pytest.mark.django_db, pytest.mark.usefixtures("small_boards")]


def test_a_session_holds_known_tiles_requests_and_a_honeypot_behind_tokens(worker_client, group):
    response = worker_client.post("/api/v1/game/sessions/", {}, format="json")
    assert response.status_code == 201, response.content
    data = response.json()
    assert data["board"] == {"columns": 8, "rows": 10}
    assert 0 <= data["seed"] < 2**32
    assert data["attribute_group"] == "stiffness"
    assert sorted(data["attributes"]) == ["hard", "medium", "soft"]
    known = [t for t in data["tiles"] if "attribute" in t]
    unknown = [t for t in data["tiles"] if "token" in t]
    assert len(known) == 3 * 2  # two images per attribute
    assert len(unknown) == 2 + 1  # two open requests and one honeypot, indistinguishable
    assert all(set(t) == {"token"} for t in unknown)
    assert len({t["token"] for t in unknown}) == 3
    kinds = SessionTile.objects.filter(session_id=data["id"])
    assert (
        sorted(kinds.values_list("kind", flat=True))
        == ["honeypot"] + ["known"] * 6 + ["unknown"] * 2
    )
    honeypot = kinds.get(kind="honeypot")
    known_labels = set(kinds.filter(kind="known").values_list("label_id", flat=True))
    assert honeypot.label_id not in known_labels  # its image is not also shown as known
    assert data["level"] == 1 and data["level_info"]["training"] is True
    assert data["target"] == engine.level_info(1)["target"]
    assert data["error_limit"] == engine.level_info(1)["error_limit"]
    assert data["boosters"] == {}
    codes, _ = engine.encode_tiles(data["tiles"])
    assert data["digest"] == engine.digest(engine.new_game(data["seed"], codes, 1))


def test_nothing_in_the_response_names_a_label_an_image_or_a_robot(worker_client, group, robot):
    data = worker_client.post("/api/v1/game/sessions/", {}, format="json").json()
    again = worker_client.post("/api/v1/game/sessions/", {}, format="json").json()
    text = json.dumps(data)
    for label in Label.objects.filter(status=Label.Status.REQUEST):
        assert label.image.sha256 not in text
        assert label.image.file.name not in text
    assert robot[0].name not in text
    assert "label" not in text and "request" not in text
    # tokens are single-session: the same requests get new tokens in the next session
    tokens = {t["token"] for t in data["tiles"] if "token" in t}
    assert tokens.isdisjoint(t["token"] for t in again["tiles"] if "token" in t)


def test_the_atlas_is_one_image_with_every_tile_and_is_reused(worker_client, group):
    data = worker_client.post("/api/v1/game/sessions/", {}, format="json").json()
    atlas = data["atlas"]
    assert atlas["columns"] * atlas["rows"] >= len(data["tiles"])
    name = GameSession.objects.get(pk=data["id"]).atlas_name
    with default_storage.open(name) as fh:
        data_bytes = fh.read()
        image = PILImage.open(io.BytesIO(data_bytes))
        assert image.format in ("PNG", "WEBP") and name.endswith(image.format.lower())
        assert image.size == (atlas["width"], atlas["height"])
        assert atlas["width"] == atlas["columns"] * atlas["tile_size"]
    assert atlas["url"].split("?")[0].endswith(name.split("/")[-1])  # signed: ?expires=&signature=
    # the same tiles in the same order with the same variant are compiled once; the
    # session's variant is its own (the unperturbed atlas is another file)
    session = GameSession.objects.get(pk=data["id"])
    from tilegame.atlas import atlas_build

    labels = [t.label for t in SessionTile.objects.filter(session=session).order_by("index")]
    size = atlas["tile_size"]
    first = atlas_build(labels=labels, tile_size=size, variant=7).name
    assert atlas_build(labels=labels, tile_size=size, variant=7).name == first
    assert name not in (first, atlas_build(labels=labels, tile_size=size).name)


def test_tiles_are_cropped_to_their_bounding_box(worker_client, robot, settings):
    from crowdplatform.labels import services
    from tests.labels.factories import stored_image
    from tilegame.atlas import atlas_build

    group = platform_group("stiffness")
    image = stored_image(robot[0], width=64, height=48)  # one flat colour, white pixel (0, 0)
    label = services.label_request_create(
        client=robot[0], group=group, bbox=[8, 8, 20, 20], image=image
    )
    atlas = atlas_build(labels=[label], tile_size=32)
    with default_storage.open(atlas.name) as fh:
        sheet = PILImage.open(io.BytesIO(fh.read())).convert("RGB")
    assert sheet.size == (32, 32)
    colours = {sheet.getpixel((x, y)) for x in range(32) for y in range(32)}
    assert len(colours) == 1 and (255, 255, 255) not in colours  # the box, not the corner


def test_the_named_group_is_used_and_an_unknown_one_is_400(worker_client, group):
    response = worker_client.post(
        "/api/v1/game/sessions/", {"attribute_group": "no-such-group"}, format="json"
    )
    assert response.status_code == 400 and "attribute_group" in response.json()
    empty = platform_group("colour", (("red", ""), ("blue", "")))
    response = worker_client.post(
        "/api/v1/game/sessions/", {"attribute_group": empty.name}, format="json"
    )
    assert response.status_code == 400 and "attribute_group" in response.json()
    response = worker_client.post(f"/api/v1/game/sessions/?group={group.pk}", {}, format="json")
    assert response.status_code == 201


def test_without_any_playable_group_the_answer_says_so(worker_client, db):
    platform_group("colour", (("red", ""), ("blue", "")))
    response = worker_client.post("/api/v1/game/sessions/", {}, format="json")
    assert response.status_code == 409
    assert response.json()["code"] == "no_playable_group"
    assert not GameSession.objects.exists()


def test_new_players_train_first_and_trained_ones_start_where_requests_appear(
    worker_client, worker, group
):
    assert Player.start(worker_client).payload["start_level"] == 1
    trained(worker, level=7)
    payload = Player.start(worker_client).payload
    assert payload["start_level"] == 3 and payload["level_info"]["training"] is False
    assert PlayerStats.objects.get(player=worker).games == 2


def test_a_new_session_closes_the_previous_one(worker_client, group):
    first = Player.start(worker_client)
    Player.start(worker_client)
    session = GameSession.objects.get(pk=first.id)
    assert session.status == GameSession.Status.ABANDONED
    assert session.closed_reason == "replaced"
    listed = worker_client.get("/api/v1/game/sessions/?status=active").json()["results"]
    assert len(listed) == 1 and listed[0]["id"] != first.id


def test_the_verified_state_is_there_for_a_resync(worker_client, group):
    player = Player.start(worker_client)
    player.play_known(2)
    assert player.submit().status_code == 200
    data = worker_client.get(f"/api/v1/game/sessions/{player.id}/").json()
    assert data["actions_verified"] == 2
    restored = engine.state_from_json(json.dumps(data["state"]))
    assert engine.digest(restored) == engine.digest(player.state) == data["digest"]
    assert data["score"] == player.state.score and data["total"] == player.state.total


def test_anonymous_callers_and_robot_tokens_are_refused(anon_client, robot_api, group):
    for client in (anon_client, robot_api):
        assert client.post("/api/v1/game/sessions/", {}, format="json").status_code in (401, 403)
        assert client.get("/api/v1/game/sessions/").status_code in (401, 403)
        assert client.get("/api/v1/game/leaderboard/").status_code in (401, 403)
        assert client.get("/api/v1/game/player/").status_code in (401, 403)
    assert anon_client.get("/api/v1/game/sessions/").status_code in (401, 403)
    assert robot_api.get("/api/v1/game/sessions/").status_code == 403
    assert not GameSession.objects.exists()


def test_session_posts_need_the_csrf_token(worker, group):
    client = APIClient(enforce_csrf_checks=True)
    client.force_login(worker)
    response = client.post("/api/v1/game/sessions/", {}, format="json")
    assert response.status_code == 403 and "CSRF" in response.json()["detail"]
    assert not GameSession.objects.exists()


def test_a_stranger_cannot_see_or_play_another_players_session(worker_client, stranger, group):
    player = Player.start(worker_client)
    player.play_known(1)
    other = APIClient()
    other.force_login(stranger)
    assert other.get(f"/api/v1/game/sessions/{player.id}/").status_code == 404
    body = player.body()
    response = other.post(f"/api/v1/game/sessions/{player.id}/moves/", body, format="json")
    assert response.status_code == 404
    assert other.get("/api/v1/game/sessions/").json()["results"] == []
    play = GameSession.objects.get(pk=player.id)
    assert play.actions_verified == 0 and play.refusals == 0  # a stranger counts nothing
    assert player.submit().status_code == 200


def test_the_atlas_is_the_smaller_lossless_encoding():
    """WebP (lossless) when it is smaller than PNG, the same pixels either way."""
    import random

    from tilegame.atlas import atlas_encode

    rng = random.Random(3)
    photo = PILImage.new("RGB", (256, 256))
    photo.putdata([(rng.randrange(80, 120), rng.randrange(256), 90) for _ in range(256 * 256)])
    flat = PILImage.new("RGB", (256, 256), "white")
    for sheet in (photo, flat):
        ext, data = atlas_encode(sheet)
        png = io.BytesIO()
        sheet.save(png, format="PNG", optimize=True)
        assert len(data) <= png.tell()
        decoded = PILImage.open(io.BytesIO(data)).convert("RGB")
        assert decoded.tobytes() == sheet.tobytes() and ext in ("webp", "png")


def test_a_typo_in_the_session_request_is_a_400_naming_it(worker_client, group):
    """``atribute_group`` used to give a session in a random group; now it names the field."""
    response = worker_client.post(
        "/api/v1/game/sessions/", {"atribute_group": group.name}, format="json"
    )
    assert response.status_code == 400 and "atribute_group" in response.json()
    assert not GameSession.objects.exists()
