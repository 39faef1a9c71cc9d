"""Test data and helpers for the game: a playable group, sessions, and a bot that plays them
with the server's own engine (the way the page does with engine.js)."""

from __future__ import annotations

from typing import Any

from crowdplatform.labels.models import AttributeGroup
from tests.labels.factories import ground_truth, label_request, platform_group
from tilegame import engine
from tilegame.models import PlayerStats, SessionTile

ATTRIBUTES = (("soft", ""), ("medium", ""), ("hard", ""))


def playable_group(
    robot_client=None, *, per_attribute: int = 2, requests: int = 2
) -> AttributeGroup:
    """``stiffness`` with ground truth for every attribute, plus open requests of a robot."""
    group = platform_group("stiffness", ATTRIBUTES)
    for name, _ in ATTRIBUTES:
        for _ in range(per_attribute):
            ground_truth(group, name)
    if robot_client is not None:
        for _ in range(requests):
            label_request(robot_client, group, min_matches=50)
    return group


def trained(user, level: int = 3) -> PlayerStats:
    """Let ``user`` start new sessions at ``level`` (past training: unknown tiles appear)."""
    stats, _ = PlayerStats.objects.get_or_create(player=user)
    stats.level = level
    stats.save(update_fields=["level"])
    return stats


class Player:
    """Plays a session like the page: engine state from the session payload, actions
    batched, digests computed locally."""

    def __init__(self, api, payload: dict[str, Any]) -> None:
        self.api = api
        self.payload = payload
        self.id = payload["id"]
        self.seed = payload["seed"]
        self.codes, self.names = engine.encode_tiles(payload["tiles"])
        self.state = engine.new_game(self.seed, self.codes, payload["start_level"])
        self.actions: list[dict[str, Any]] = []
        self.results: list[dict[str, Any]] = []

    @classmethod
    def start(cls, api, **body) -> Player:
        response = api.post("/api/v1/game/sessions/", body, format="json")
        assert response.status_code == 201, response.content
        return cls(api, response.json())

    def do(self, action: dict[str, Any]) -> dict[str, Any]:
        result = engine.apply(self.state, action)
        self.actions.append(action)
        self.results.append(dict(result))
        return dict(result)

    def chains(self) -> list[list[list[int]]]:
        return engine.valid_chains(self.state)

    def kinds(self) -> dict[int, str]:
        return dict(SessionTile.objects.filter(session_id=self.id).values_list("index", "kind"))

    def chain_with(self, kind: str | None) -> list[list[int]] | None:
        """A clearing chain holding a tile of ``kind`` (None: only known tiles)."""
        kinds = self.kinds()
        for chain in self.chains():
            tiles = [self.state.board[r * engine.COLS + c] for c, r in chain]
            unknown = [t for t in tiles if self.codes[t] == engine.UNKNOWN]
            if kind is None and not unknown:
                return chain
            if kind is not None and unknown and kinds[unknown[0]] == kind:
                return chain
        return None

    def error_chain(self) -> list[list[int]]:
        """A legal chain of three known tiles that does not clear (mixed attributes)."""
        board, codes = self.state.board, self.codes
        for m in range(engine.CELLS):
            for a in engine.NEIGHBOURS[m]:
                for b in engine.NEIGHBOURS[m]:
                    trio = [codes[board[i]] for i in (a, m, b)]
                    if a != b and engine.UNKNOWN not in trio and len(set(trio)) > 1:
                        return [[i % engine.COLS, i // engine.COLS] for i in (a, m, b)]
        raise AssertionError("no mixed chain on the board")

    def play_known(self, n: int) -> None:
        for _ in range(n):
            self.do({"type": "chain", "cells": self.chain_with(None) or self.chains()[0]})

    def body(self, start: int = 0, end: int | None = None, **over) -> dict[str, Any]:
        end = len(self.actions) if end is None else end
        prefix = engine.replay(
            self.seed, self.codes, self.actions[:end], self.payload["start_level"]
        )[0]
        body = {
            "seed": self.seed,
            "start": start,
            "actions": self.actions[start:end],
            "digest": engine.digest(prefix),
        }
        body.update(over)
        return body

    def submit(self, start: int = 0, end: int | None = None, **over):
        return self.api.post(
            f"/api/v1/game/sessions/{self.id}/moves/", self.body(start, end, **over), format="json"
        )


__all__ = ["ATTRIBUTES", "Player", "playable_group", "trained"]
