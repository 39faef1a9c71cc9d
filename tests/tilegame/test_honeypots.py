"""Honeypots cannot be told from requests: they come from a held-back pool of ground truth
that is never shown as known tiles, every tile is re-drawn per session (no pixel hash
repeats), and nothing the client receives -- field, order, counter or image -- moves
differently for a honeypot than for a request."""

from __future__ import annotations

import hashlib
import io
import random

import numpy as np
import pytest
from django.core.files.storage import default_storage
from PIL import Image as PILImage

from crowdplatform.labels.models import Label
from robots.sim.crowd import atlas_tiles
from tests.labels.factories import ground_truth, platform_group
from tests.tilegame.game_factories import Player, playable_group, trained
from tilegame import engine, services
from tilegame.models import GameSession, HeldBackLabel, SessionTile

pytestmark = [pytest.mark.django_db, pytest.mark.usefixtures("small_boards")]


def _kinds(session_id: int) -> dict[int, SessionTile]:
    return {t.index: t for t in SessionTile.objects.filter(session_id=session_id)}


def _known_and_honeypots(session_ids) -> tuple[set[int], set[int]]:
    tiles = SessionTile.objects.filter(session_id__in=list(session_ids))
    known = set(tiles.filter(kind="known").values_list("label_id", flat=True))
    honey = set(tiles.filter(kind="honeypot").values_list("label_id", flat=True))
    return known, honey


def _sheet(session: GameSession) -> np.ndarray:
    with default_storage.open(session.atlas_name) as fh:
        return np.asarray(PILImage.open(io.BytesIO(fh.read())).convert("RGB"))


def _tile_hashes(session: GameSession) -> list[str]:
    tiles = atlas_tiles(
        _sheet(session), session.tile_size, session.atlas_columns, len(session.tile_codes)
    )
    return [hashlib.sha256(t.tobytes()).hexdigest() for t in tiles]


def test_held_back_ground_truth_is_never_a_known_tile_and_is_where_honeypots_come_from(
    worker, robot
):
    group = playable_group(robot[0], per_attribute=4, requests=2)
    sessions = [
        services.game_session_create(player=worker, rng=random.Random(i)).pk for i in range(12)
    ]
    held = set(HeldBackLabel.objects.values_list("label_id", flat=True))
    assert len(held) == 3  # ceil(0.25 x 4) = 1 of each attribute's four
    known, honey = _known_and_honeypots(sessions)
    assert known and not known & held
    assert honey and honey <= held
    for pk in sessions:  # a new player's session: one honeypot, whatever the draw
        assert [t.kind for t in _kinds(pk).values()].count("honeypot") >= 1
    assert (
        all(Label.objects.get(pk=pk).status == Label.Status.GROUND_TRUTH for pk in held)
        and group.labels.filter(pk__in=held).count() == 3
    )


def test_a_group_whose_ground_truth_all_fits_on_the_board_still_gets_honeypots(worker, settings):
    """``object-type``: five images per attribute and five shown per attribute used to
    leave nothing to disguise; the pool holds some back."""
    settings.TILEGAME_IMAGES_PER_ATTRIBUTE = 5
    group = platform_group("object-type", (("fork", ""), ("knife", ""), ("spoon", "")))
    for name in ("fork", "knife", "spoon"):
        for _ in range(5):
            ground_truth(group, name)
    sessions = [
        services.game_session_create(player=worker, group=group, rng=random.Random(i)).pk
        for i in range(5)
    ]
    known, honey = _known_and_honeypots(sessions)
    assert honey and not known & honey
    for pk in sessions:
        kinds = [t.kind for t in _kinds(pk).values()]
        assert kinds.count("known") == 3 * 3  # 5 - ceil(0.25 x 5) = 3 known per attribute
        # no requests: the two request slots and the honeypot are all honeypots
        assert kinds.count("honeypot") == 3


def test_ground_truth_added_later_joins_the_pool_before_any_session_shows_it(worker, robot):
    group = playable_group(robot[0], per_attribute=4, requests=0)
    first = [services.game_session_create(player=worker, rng=random.Random(i)).pk for i in range(6)]
    shown, _ = _known_and_honeypots(first)
    newer = ground_truth(group, "soft")  # soft: 5 images now, so 2 held back
    services.game_session_create(player=worker, rng=random.Random(99))
    soft = HeldBackLabel.objects.filter(attribute__name="soft")
    assert soft.count() == 2 and soft.filter(label=newer).exists()
    assert not set(soft.values_list("label_id", flat=True)) & shown


def test_sessions_past_training_get_more_than_one_honeypot(worker_client, worker, robot):
    group = playable_group(robot[0], per_attribute=8, requests=2)  # 2 held back each
    fresh = Player.start(worker_client).id
    trained(worker, level=3)
    later = Player.start(worker_client).id
    assert [t.kind for t in _kinds(fresh).values()].count("honeypot") == 1
    kinds = [t.kind for t in _kinds(later).values()]
    assert kinds.count("honeypot") == 2 and kinds.count("unknown") == 2
    # with fewer requests waiting, honeypots take their slots: as many tokens as before
    Label.objects.filter(group=group, status=Label.Status.REQUEST).update(
        status=Label.Status.WITHDRAWN
    )
    emptier = Player.start(worker_client)
    assert sum("token" in t for t in emptier.payload["tiles"]) == 4
    assert [t.kind for t in _kinds(emptier.id).values()].count("honeypot") == 4


def test_no_pixel_hash_repeats_across_sessions_yet_the_images_look_the_same(worker, robot):
    playable_group(robot[0], per_attribute=3, requests=2)
    trained(worker, level=3)
    sessions = [services.game_session_create(player=worker, rng=random.Random(i)) for i in range(4)]
    seen: dict[str, int] = {}
    pixels: dict[int, list[np.ndarray]] = {}
    for session in sessions:
        hashes = _tile_hashes(session)
        tiles = atlas_tiles(
            _sheet(session), session.tile_size, session.atlas_columns, len(session.tile_codes)
        )
        for digest in hashes:
            assert digest not in seen, "a tile's pixels repeat from an earlier session"
            seen[digest] = session.pk
        for t, pix in zip(_kinds(session.pk).values(), tiles, strict=True):
            pixels.setdefault(t.label_id, []).append(pix.astype(int))
    repeated = [p for p in pixels.values() if len(p) > 1]
    assert repeated  # the same images did come back...
    for first, again in ((p[0], p[1]) for p in repeated):
        assert np.abs(first - again).mean() < 3.0  # ... and look the same to a person


def _profile(api) -> dict:
    return api.get("/api/v1/game/player/").json()


def _one_match(api, worker, kind: str) -> tuple[dict, dict, dict]:
    """A fresh level-3 session: known chains until a 3-cell chain through a ``kind`` tile
    shows, those sent first; then that one match alone. Returns the payload, the match
    batch's response and the profile's change it caused."""
    for _ in range(40):
        player = Player.start(api)
        for _ in range(10):
            chain = player.chain_with(kind)
            if chain is not None:
                break
            if player.state.phase != engine.PLAYING:
                break
            player.do({"type": "chain", "cells": player.chain_with(None) or player.chains()[0]})
        if chain is None or player.state.phase != engine.PLAYING:
            continue
        if player.actions:
            assert player.submit().status_code == 200
        before = _profile(api)
        start = len(player.actions)
        player.do({"type": "chain", "cells": chain})
        response = player.submit(start=start)
        assert response.status_code == 200, response.content
        after = _profile(api)
        # the best score follows from the client's own total, whatever the tile was
        assert after.pop("best_score") == max(before.pop("best_score"), response.json()["total"])
        delta = {
            k: after[k] - before[k]
            for k in after
            if isinstance(after[k], int | float) and not isinstance(after[k], bool)
        }
        others = {k: (before[k], after[k]) for k in after if k not in delta}
        return player.payload, response.json(), {"delta": delta, "others": others}
    raise AssertionError(f"no chain through a {kind} tile in 40 sessions")


def test_nothing_the_client_receives_separates_honeypots_from_requests(
    worker_client, worker, robot
):
    """Across several sessions of one account: the same fields, tokens of one shape, both
    orders, and a match on either moves every response and counter alike."""
    group = playable_group(robot[0], per_attribute=4, requests=2)
    Label.objects.filter(group=group, status=Label.Status.REQUEST).update(min_matches=10_000)
    trained(worker, level=3)
    orders = set()
    for seed in range(8):
        session = services.game_session_create(player=worker, rng=random.Random(seed))
        payload = worker_client.get(f"/api/v1/game/sessions/{session.pk}/").json()
        kinds = _kinds(session.pk)
        tokens = [(i, t) for i, t in enumerate(payload["tiles"]) if "token" in t]
        assert {kinds[i].kind for i, _ in tokens} == {"unknown", "honeypot"}
        for _, tile in tokens:
            assert set(tile) == {"token"} and len(tile["token"]) == 24, tile
        orders.add(tuple(kinds[i].kind for i, _ in tokens))
    firsts = {order[0] for order in orders}
    assert firsts == {"unknown", "honeypot"}  # neither kind comes first by rule

    payload_h, moves_h, profile_h = _one_match(worker_client, worker, "honeypot")
    payload_r, moves_r, profile_r = _one_match(worker_client, worker, "unknown")
    assert set(payload_h) == set(payload_r)
    assert set(moves_h) == set(moves_r)
    for key in ("accepted", "duplicate", "xp_gained", "events", "status", "phase", "errors"):
        assert moves_h[key] == moves_r[key], key
    assert profile_h["delta"] == profile_r["delta"]
    assert profile_h["delta"]["images_labelled"] == 1
    assert set(profile_h["others"]) == set(profile_r["others"])
    assert "reliability" not in profile_h["others"] and "honeypot_matches" not in moves_h
