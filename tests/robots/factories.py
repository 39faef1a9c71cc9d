"""Test data for the imitation platform side: build answers through the ORM, fake sources."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import timedelta

import numpy as np
from django.contrib.auth import get_user_model
from django.utils import timezone

from robots.imitation.synthetic import make_demonstrations


@dataclass(frozen=True)
class FakeDemonstration:
    """Same fields as hits.datasets.Demonstration (the contract in notes/hits_contract)."""

    key: str
    grid: tuple[int, ...]
    class_name: str
    part_names: tuple[str, str, str, str]
    source: str = "crowd"
    worker_id: int | None = None
    campaign_id: int = 1


@dataclass(frozen=True)
class FakeSatisfaction:
    mean: float
    normalised: float
    count: int


def rating(mean: float, count: int = 3) -> FakeSatisfaction:
    return FakeSatisfaction(mean=mean, normalised=(mean - 1) / 4, count=count)


def synthetic_demos(n_per_class: int = 12, random_state: int = 1) -> list[FakeDemonstration]:
    grids, classes, parts = make_demonstrations(n_per_class, random_state=random_state)
    return [
        FakeDemonstration(
            key=f"assignment:{1000 + i}",
            grid=tuple(int(c) for c in grids[i]),
            class_name=str(classes[i]),
            part_names=tuple(str(p) for p in parts[i]),
        )
        for i in range(grids.shape[0])
    ]


def grid_from_rows(rows: list[str], top: int = 0, left: int = 0) -> tuple[int, ...]:
    """A 9 x 9 grid from rows of '.RYGB' drawn at (top, left)."""
    codes = {".": 0, "R": 1, "Y": 2, "G": 3, "B": 4}
    g = np.zeros((9, 9), dtype=int)
    for r, row in enumerate(rows):
        for c, ch in enumerate(row):
            g[top + r, left + c] = codes[ch]
    return tuple(int(v) for v in g.ravel())


def _plain_user(username: str):
    """A user without a usable password (factory users hash one, which is slow)."""
    user, _ = get_user_model().objects.get_or_create(username=username)
    return user


def build_campaign(*, owner=None, title: str = "Build models", data_source: str = "crowd"):
    from hits.models import Campaign

    return Campaign.objects.create(
        kind="build",
        title=title,
        status="published",
        owner_user=owner or _plain_user("requester-r"),
        assignment_duration=timedelta(minutes=10),
        lifetime=timedelta(days=3),
        auto_approval_delay=timedelta(days=1),
        config={"data_source": data_source, "instruction_variant": "concise", "specified": "full"},
    )


def build_answer(
    campaign,
    *,
    grid,
    class_name: str,
    part_names,
    worker=None,
    status: str = "approved",
):
    """One HIT of ``campaign`` with one assignment in ``status`` answering ``grid``.

    Every HIT is new, so one worker may answer them all (password hashing is slow).
    """
    from hits.models import HIT, Assignment

    now = timezone.now()
    hit = HIT.objects.create(
        campaign=campaign, payload={"class_name": class_name, "part_names": list(part_names)}
    )
    submitted = status in ("submitted", "approved", "rejected")
    return Assignment.objects.create(
        hit=hit,
        worker=worker or _plain_user("builder"),
        status=status,
        answer=(
            {"cells": [int(c) for c in grid], "title": "", "part_names": list(part_names)}
            if submitted
            else None
        ),
        accepted_at=now - timedelta(minutes=5),
        deadline=now + timedelta(minutes=5),
        submitted_at=now if submitted else None,
        reviewed_at=now if status in ("approved", "rejected") else None,
    )


# --------------------------------------------------------------- imitation requests
TREE = (
    ".........",
    "...GGG...",
    "..GGRGG..",
    "..GGGGG..",
    "...GGG...",
    "....Y....",
    "....Y....",
    ".........",
    ".........",
)


def crowd_grid(class_name: str, part_names, seed: int) -> list[int]:
    """A simulated worker's model of ``class_name`` with only the colours the HIT names
    (robots.sim.crowd_demos draws it; blocks of unnamed colours are left out)."""
    from robots.sim.crowd_demos import draw_model

    for attempt in range(20):
        grid = draw_model(" ".join(class_name.split()).casefold(), seed * 31 + attempt)
        cells = [int(c) if c and part_names[c - 1] else 0 for c in grid]
        if any(cells):
            return cells
    raise AssertionError(f"no model of {class_name} fits {part_names}")


def answer_build_hits(campaign, *, seed: int = 0) -> int:
    """Every open build HIT of ``campaign`` answered by its own plain worker (services)."""
    from hits.models import HIT
    from hits.services import assignment_accept, assignment_submit

    n = 0
    for hit in HIT.objects.filter(campaign=campaign).order_by("id"):
        worker = _plain_user(f"builder-{campaign.pk}-{hit.pk}")
        assignment = assignment_accept(hit=hit, worker=worker)
        names = hit.payload["part_names"]
        cells = crowd_grid(hit.payload["class_name"], names, seed + hit.pk)
        assignment_submit(
            assignment=assignment, answer={"cells": cells, "title": "", "part_names": names}
        )
        n += 1
    return n


def answer_rate_hits(campaign, *, raters: int) -> int:
    """Every rate HIT answered by ``raters`` plain workers (bigger models rated higher)."""
    from hits.models import HIT
    from hits.services import assignment_accept, assignment_submit

    n = 0
    for hit in HIT.objects.filter(campaign=campaign).order_by("id"):
        for k in range(raters):
            worker = _plain_user(f"rater-{campaign.pk}-{k}")
            assignment = assignment_accept(hit=hit, worker=worker)
            ratings = {
                m["id"]: 1 + min(4, sum(1 for c in m["grid"] if c) // 5)
                for m in hit.payload["models"]
            }
            assignment_submit(assignment=assignment, answer={"ratings": ratings})
            n += 1
    return n


def imitation_at_choosing(request):
    """Move ``request`` straight to step 6 with a small synthetic goal model (the crowd's
    steps skipped: for page tests that need candidates quickly)."""
    from robots.learning import services
    from robots.learning.imitation_requests import _move
    from robots.learning.models import GoalModelVersion

    version = services.goal_model_train(
        source=GoalModelVersion.Source.SYNTHETIC, synthetic={"n_per_class": 6, "random_state": 3}
    )
    inference = services.goal_infer(grid=request.grid, version=version)
    candidates = services.candidates_find(grid=request.grid, version=version)
    _move(
        request,
        "choosing",
        goal_model=version,
        inference=inference,
        candidates=candidates,
    )
    return request
