"""The pieces the bottle and glove scenarios share: the players see a request's tile as
the game draws it, and the robot acts only on the jobs of its own requests."""

from __future__ import annotations

import io

import numpy as np
from django.core.files.base import ContentFile
from PIL import Image as PILImage

from robots.scenarios._crowd import JobInbox, tile_like
from robots.sim.crowd import fingerprint


def test_a_tile_is_drawn_as_the_game_draws_it():
    from tilegame.atlas import tile_fit

    rng = np.random.default_rng(3)
    image = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
    buffer = io.BytesIO()
    PILImage.fromarray(image).save(buffer, format="PNG")
    box = [37, 12, 22, 71]
    game = np.asarray(tile_fit(ContentFile(buffer.getvalue(), name="x.png"), box, 128))
    ours = tile_like(image, box, 128)
    assert ours.shape == game.shape == (128, 128, 3)
    assert np.abs(fingerprint(ours) - fingerprint(game)).mean() < 0.5


class FakeClient:
    """Records the SDK calls the inbox makes; the queue holds what claims return."""

    def __init__(self):
        self.requests, self.outcomes, self.queue = [], [], []

    def request_label(self, **fields):
        self.requests.append(fields)
        return {"id": 100 + len(self.requests)}

    def claim_jobs(self, **options):
        jobs, self.queue = self.queue, []
        return jobs

    def report_outcome(self, job, status, outcome=None):
        self.outcomes.append((job["id"], status, outcome))
        return job


def test_the_inbox_asks_with_the_job_and_answers_from_claimed_jobs_only():
    client = FakeClient()
    inbox = JobInbox(client, "sim-stiffness", "grasp_object", describe=lambda: {"object": "o1"})
    inbox.claim_every = 0.0
    ticket = inbox.ask(b"png", (1, 2, 3, 4))
    sent = client.requests[0]
    assert sent["on_accept_job"] == {"kind": "grasp_object", "payload": {"object": "o1"}}
    assert sent["bbox"] == [1, 2, 3, 4] and sent["attribute_group"] == "sim-stiffness"
    assert inbox.poll(ticket) is None
    client.queue = [
        {"id": 7, "payload": {"label": {"id": 999, "attribute": "soft"}}},  # not asked now
        {"id": 8, "payload": {"object": "o1", "label": {"id": ticket, "attribute": "hard"}}},
    ]
    assert inbox.poll(ticket) == "hard"
    assert client.outcomes == [(7, "failed", {"reason": "not asked in this run"})]
    inbox.finish(ticket, {"outcome": "lifted"})
    assert client.outcomes[-1] == (8, "done", {"outcome": "lifted"})
