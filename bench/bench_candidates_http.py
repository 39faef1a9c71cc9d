"""``POST /api/v1/imitation/candidates/`` at 100 k approved demonstrations: the path that
reads every demonstration and rating per request against the candidate pool stored with
the model version, with the pure ranking as the peer, all in this run (not a test).

    python bench/bench_candidates_http.py [--n 100000] [--ratings 20000] [--requests 30]
                                          [--old-requests 2]

It makes a scratch database (SQLite in a temporary folder; with ``DATABASE_URL`` set to a
PostgreSQL server, a scratch database on that server, dropped at the end), migrates it
and stores ``--n`` approved build answers drawn by
:func:`robots.imitation.synthetic.make_demonstrations` (nine classes) and approved rate
answers of ten ratings each (``--ratings`` ratings in all, over random demonstrations).
Then:

1. **training**: the approved answers are read once (``hits.datasets.demonstrations``,
   traced on its own: it is the same for both), then ``goal_model_train`` runs twice on
   them, each under ``tracemalloc`` (peak traced memory: every numpy buffer and Python
   object allocated during the call): *old*, as trained before the pool was stored (a
   second fit on the 80 % for the held-out metrics, no pool); *new*, one fit, the probe
   ``model.without(test rows)``, the pool built and stored. Both store the same held-out
   metrics (checked). ``--end-to-end`` also traces one plain call that reads the answers
   itself.
2. **requests**, in-process through Django's test client with a robot token (DEBUG off,
   one user model per request drawn from the demonstrations, class inferred by the
   model): ``--old-requests`` against the old version (no stored pool: every request reads
   and validates every build answer and every rating), then ``--requests`` against the new
   one (the stored pool, loaded once; the satisfaction vector cached until a rate answer
   is approved; the first request, which loads both, is timed apart). The answers of the
   two paths to the same grids are compared (identical apart from ``model_version``).
3. **peers** on the same grids, in this process: ``CandidatePool.query`` alone (the pure
   ranking of the pool path), the pure ranking of the old path (filter the class,
   :func:`robots.imitation.search.rank` three times and ``visual_distance`` on arrays
   already in memory) and ``GET /api/v1/me/`` through the same client (the framework).

It prints milliseconds per request and the ratios. About a minute at the defaults on a
2-core machine, most of it the old path (writing and reading 100 k answers).
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CANDIDATES = "/api/v1/imitation/candidates/"
ME = "/api/v1/me/"


# ------------------------------------------------------------------ the database
def scratch_database() -> tuple[str, Any]:
    """Point Django at a scratch database; return its description and a clean-up."""
    url = os.environ.get("DATABASE_URL", "")
    if url.startswith(("postgres://", "postgresql://")):
        import psycopg

        name = f"bench_candidates_{secrets.token_hex(4)}"
        with psycopg.connect(url, autocommit=True, connect_timeout=5) as conn:
            conn.execute(f'CREATE DATABASE "{name}"')
        base, _, _ = url.rpartition("/")
        os.environ["DATABASE_URL"] = f"{base}/{name}"

        def drop() -> None:
            from django.db import connections

            connections.close_all()
            with psycopg.connect(url, autocommit=True, connect_timeout=5) as conn:
                conn.execute(f'DROP DATABASE IF EXISTS "{name}"')

        return f"PostgreSQL (scratch database {name})", drop
    folder = tempfile.TemporaryDirectory(prefix="bench-candidates-")
    os.environ["DATABASE_URL"] = f"sqlite:///{folder.name}/bench.sqlite3"
    os.environ.setdefault("VAR_DIR", folder.name)
    return "SQLite (temporary file)", folder.cleanup


def setup_django() -> None:
    os.environ.setdefault("DJANGO_SETTINGS_MODULE", "crowdplatform.settings")
    os.environ["DJANGO_DEBUG"] = "0"  # no query log, production-like responses
    os.environ.setdefault("DJANGO_ALLOWED_HOSTS", "testserver")
    os.environ["API_THROTTLE_ROBOT"] = "1000000/min"
    os.environ["API_THROTTLE_USER"] = "1000000/min"
    import django

    django.setup()
    from django.core.management import call_command

    call_command("migrate", verbosity=0)


def store_answers(n: int, n_ratings: int, seed: int = 0) -> tuple[Any, list[str]]:
    """``n`` approved build answers and ``n_ratings`` ratings in approved rate answers.

    Written with ``executemany`` (explicit ids, then the sequences reset): the ORM's
    ``bulk_create`` would take most of the run on 200 k objects.
    """
    from datetime import timedelta

    import numpy as np
    from django.contrib.auth import get_user_model
    from django.core.management.color import no_style
    from django.db import connection, transaction
    from django.utils import timezone

    from hits.models import HIT, Assignment, Campaign
    from robots.imitation.synthetic import make_demonstrations

    grids, classes, parts = make_demonstrations(-(-n // 9), random_state=seed)
    grids, classes, parts = grids[:n], classes[:n], parts[:n]
    user_model = get_user_model()
    owner = user_model.objects.create(username="bench-requester")
    n_rate = -(-n_ratings // 10)
    raters = user_model.objects.bulk_create(
        user_model(username=f"bench-rater-{i}") for i in range(max(n_rate, 1))
    )
    now = timezone.now()
    common = {
        "status": "published",
        "owner_user": owner,
        "assignment_duration": timedelta(minutes=10),
        "lifetime": timedelta(days=3),
        "auto_approval_delay": timedelta(days=1),
    }
    build = Campaign.objects.create(
        kind="build", title="Build", config={"data_source": "crowd"}, **common
    )
    rate = Campaign.objects.create(kind="rate", title="Rate", config={}, **common)
    stamp = connection.ops.adapt_datetimefield_value
    created, accepted, deadline = (
        stamp(now),
        stamp(now - timedelta(minutes=5)),
        stamp(now + timedelta(minutes=5)),
    )
    hit_rows, answer_rows = [], []
    for i in range(n):
        names = parts[i].tolist()
        hit_rows.append(
            (i + 1, build.pk, json.dumps({"class_name": str(classes[i]), "part_names": names}))
        )
        answer = {"cells": grids[i].tolist(), "title": "", "part_names": names}
        answer_rows.append((i + 1, i + 1, raters[0].pk, json.dumps(answer)))
    rng = np.random.default_rng(seed)
    for j in range(n_rate):
        chosen = rng.choice(n, size=10, replace=False)
        ratings = {
            f"assignment:{int(i) + 1}": int(v)
            for i, v in zip(chosen, rng.integers(1, 6, 10), strict=True)
        }
        hit_rows.append((n + j + 1, rate.pk, "{}"))
        answer_rows.append((n + j + 1, n + j + 1, raters[j].pk, json.dumps({"ratings": ratings})))
    hit_sql = (
        f"INSERT INTO {HIT._meta.db_table} (id, campaign_id, payload, is_gold, mturk_hit_id, "  # noqa: S608
        "created_at, extra_assignments) VALUES (%s, %s, %s, %s, '', %s, 0)"
    )
    answer_sql = (
        f"INSERT INTO {Assignment._meta.db_table} (id, hit_id, worker_id, status, answer, "  # noqa: S608
        "accepted_at, deadline, submitted_at, reviewed_at, feedback, mturk_assignment_id) "
        "VALUES (%s, %s, %s, 'approved', %s, %s, %s, %s, %s, '', '')"
    )
    with transaction.atomic(), connection.cursor() as cursor:
        cursor.executemany(hit_sql, [(*row, False, created) for row in hit_rows])
        cursor.executemany(
            answer_sql, [(*row, accepted, deadline, created, created) for row in answer_rows]
        )
        for sql in connection.ops.sequence_reset_sql(no_style(), [HIT, Assignment]):
            cursor.execute(sql)
    if connection.vendor == "postgresql":  # the statistics autovacuum would gather
        with connection.cursor() as cursor:
            cursor.execute("ANALYZE")
    return grids, [f"assignment:{i + 1}" for i in range(n)]


# ------------------------------------------------------------------ training
def old_training(monkeypatch: list) -> None:
    """Make ``goal_model_train`` train as before: two fits, no pool stored."""
    from robots.imitation.goal_model import GoalModel
    from robots.learning import services, training

    def two_fits(data, *, alpha=training.ALPHA):
        training.check_training_set(data)
        split = training.held_out_split(len(data))
        held_out = None
        if split is not None:
            test, train = split
            probe = GoalModel(alpha=alpha).fit(
                data.grids[train], data.classes[train], data.parts[train]
            )
            held_out = {
                "train": int(train.size),
                "test": int(test.size),
                "seed": training.SPLIT_SEED,
                **training._accuracies(probe, data, test),
            }
        model, metrics = real_fit(data, alpha=alpha)
        metrics["held_out"] = held_out
        return model, metrics

    class NoPool:
        def to_bytes(self) -> None:
            return None

    real_fit = services.fit_and_evaluate
    saved = [
        (services, "fit_and_evaluate", real_fit),
        (services, "build_candidate_pool", services.build_candidate_pool),
    ]
    services.fit_and_evaluate = two_fits
    services.build_candidate_pool = lambda data: NoPool()
    monkeypatch.extend(saved)


def traced(fn) -> tuple[Any, float, float, float]:
    """``fn()``, its wall time (s), its peak traced memory and what it left allocated (MB)."""
    tracemalloc.start()
    started = time.perf_counter()
    try:
        value = fn()
    finally:
        elapsed = time.perf_counter() - started
        current, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    return value, elapsed, peak / 1e6, current / 1e6


# ------------------------------------------------------------------ requests
def timed_posts(client, token: str, grids: list[list[int]]) -> tuple[list[float], list[dict]]:
    times, bodies = [], []
    for grid in grids:
        started = time.perf_counter()
        response = client.post(
            CANDIDATES,
            data=json.dumps({"grid": grid}),
            content_type="application/json",
            HTTP_AUTHORIZATION=f"Token {token}",
        )
        times.append(time.perf_counter() - started)
        if response.status_code != 200:
            raise SystemExit(f"candidates answered {response.status_code}: {response.content!r}")
        bodies.append(response.json())
    return times, bodies


def ms(seconds: float) -> str:
    return f"{1000 * seconds:9.2f} ms"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--n", type=int, default=30_000, help="approved build answers (the README: 100000)"
    )
    parser.add_argument("--ratings", type=int, default=20_000, help="ratings in all")
    parser.add_argument("--requests", type=int, default=30, help="requests on the pool path")
    parser.add_argument("--old-requests", type=int, default=2, help="requests on the old path")
    parser.add_argument(
        "--end-to-end",
        action="store_true",
        help="also trace one unpatched goal_model_train (reads the answers itself; slower)",
    )
    args = parser.parse_args()

    where, cleanup = scratch_database()
    try:
        run(args, where)
    finally:
        cleanup()


def run(args: argparse.Namespace, where: str) -> None:
    started = time.perf_counter()
    setup_django()
    migrated = time.perf_counter()
    import numpy as np
    from django.contrib.auth import get_user_model
    from django.test import Client

    from crowdplatform.accounts.services import robot_client_create
    from robots.imitation.search import SCORES, difficulty, rank, visual_distance
    from robots.learning import selectors, services
    from robots.learning.models import GoalModelVersion
    from robots.learning.training import filter_class

    grids, keys = store_answers(args.n, args.ratings)
    print(
        f"database: {where}; {args.n} approved build answers, {args.ratings} ratings "
        f"(migrated in {migrated - started:.1f} s, stored in {time.perf_counter() - migrated:.1f} s)"
    )
    owner = get_user_model().objects.create(username="bench-robot-owner")
    _, token = robot_client_create(name="bench robot", owner=owner, verified=True)
    client = Client()
    rng = np.random.default_rng(1)
    n_grids = max(args.requests, args.old_requests)
    asked = [grids[int(i)].tolist() for i in rng.choice(len(grids), size=n_grids, replace=False)]

    # 1. training, old then new, on the answers read once (the read is the same for both)
    read = selectors.approved_demonstrations
    demos, read_s, read_mb, resident_mb = traced(read)
    restore: list = [(selectors, "approved_demonstrations", read)]
    selectors.approved_demonstrations = lambda **kwargs: demos
    try:
        old_training(restore)
        old_version, old_s, old_mb, _ = traced(services.goal_model_train)
        for owner_obj, name, value in restore[1:]:
            setattr(owner_obj, name, value)
        new_version, new_s, new_mb, _ = traced(services.goal_model_train)
    finally:
        for owner_obj, name, value in restore:
            setattr(owner_obj, name, value)
    demos = []
    assert old_version.metrics["held_out"] == new_version.metrics["held_out"]
    assert old_version.training_size == new_version.training_size == args.n
    assert GoalModelVersion.objects.filter(pk=old_version.pk, candidate_pool__isnull=True).exists()
    pool_bytes = new_version.metrics["candidate_pool"]["bytes"]
    print(f"\ngoal_model_train at {args.n} demonstrations (tracemalloc peaks)")
    print(
        f"  reading the approved answers {read_s:6.1f} s  peak {read_mb:7.1f} MB, "
        f"{resident_mb:.1f} MB kept (the same for both; done once, outside the two below)"
    )
    print(f"  old: two fits, no pool       {old_s:6.1f} s  peak {old_mb:7.1f} MB")
    print(f"  new: one fit + pool stored   {new_s:6.1f} s  peak {new_mb:7.1f} MB")
    print(
        f"  old / new: {old_s / new_s:.2f}x time, {old_mb / new_mb:.2f}x peak memory; "
        f"pool {pool_bytes / 1e6:.1f} MB stored; held-out metrics identical "
        f"(class {new_version.metrics['held_out']['class']:.4f})"
    )

    if args.end_to_end:
        whole, whole_s, whole_mb, _ = traced(services.goal_model_train)
        print(
            f"  end to end, one call: read + one fit + pool {whole_s:6.1f} s  peak {whole_mb:7.1f} MB"
        )
        GoalModelVersion.objects.filter(pk=whole.pk).delete()

    # 2. requests: the old version serves first (the new one is set aside meanwhile)
    GoalModelVersion.objects.filter(pk=new_version.pk).update(status="training")
    selectors.clear_caches()
    selectors.serving_goal_model()  # the goal model loaded: time the candidate search only
    old_times, old_bodies = timed_posts(client, token, asked[: args.old_requests])
    GoalModelVersion.objects.filter(pk=new_version.pk).update(status="ready")
    selectors.clear_caches()
    first_times, _ = timed_posts(client, token, asked[:1])
    new_times, new_bodies = timed_posts(client, token, asked[: args.requests])
    for old, new in zip(old_bodies, new_bodies, strict=False):
        assert old.pop("model_version") == old_version.version
        assert new.pop("model_version") == new_version.version
        assert old == new, "the two paths answered differently"
    me_times = []
    for _ in range(args.requests):
        begun = time.perf_counter()
        assert client.get(ME, HTTP_AUTHORIZATION=f"Token {token}").status_code == 200
        me_times.append(time.perf_counter() - begun)

    # 3. the pure rankings on the same grids
    version, model = selectors.serving_goal_model()
    pool = selectors.stored_candidate_pool(version)
    satisfaction, _ = selectors.pool_satisfaction(version, pool)
    data_grids = pool.grids.astype(np.int64)
    classes = pool.class_names[pool.class_ids]
    from robots.learning.training import TrainingSet

    no_parts = np.zeros((len(pool), 4), dtype=str)
    arrays = TrainingSet(keys=pool.keys, grids=data_grids, classes=classes, parts=no_parts)
    query_times, rank_times = [], []
    for body, grid in zip(new_bodies, asked, strict=False):
        z = np.asarray(grid, dtype=np.int64)
        begun = time.perf_counter()
        pool.query(z, body["class_name"], satisfaction, satisfaction_range=(0.0, 1.0))
        query_times.append(time.perf_counter() - begun)
    for body, grid in zip(old_bodies, asked, strict=False):
        z = np.asarray(grid, dtype=np.int64)
        begun = time.perf_counter()
        rows = filter_class(arrays, body["class_name"])
        g = arrays.grids[rows]
        for score in SCORES:
            rank(g, score, z=z, satisfaction=satisfaction[rows], satisfaction_range=(0.0, 1.0))
        difficulty(g)
        visual_distance(g, z)
        rank_times.append(time.perf_counter() - begun)

    med = statistics.median
    old_ms, new_ms = med(old_times), med(new_times)
    q_ms, r_ms, me_ms = med(query_times), med(rank_times), med(me_times)
    pool_size = statistics.mean(b["pool_size"] for b in new_bodies)
    print(
        f"\nPOST {CANDIDATES} (median per request; class inferred; ~{pool_size:.0f} "
        f"demonstrations of the class)"
    )
    print(f"  old path, no stored pool      {ms(old_ms)}   ({len(old_times)} requests)")
    print(f"  pool path, first request      {ms(first_times[0])}   (loads pool and ratings)")
    print(f"  pool path                     {ms(new_ms)}   ({len(new_times)} requests)")
    print(f"  peer: CandidatePool.query     {ms(q_ms)}")
    print(f"  peer: old pure ranking        {ms(r_ms)}   (rank x3 + visual_distance)")
    print(f"  peer: GET {ME}          {ms(me_ms)}")
    print(f"  old path / pool path          {old_ms / new_ms:9.1f}x")
    print(f"  pool path / its pure ranking  {new_ms / q_ms:9.2f}x")
    print(f"  pool path / GET /me/          {new_ms / me_ms:9.2f}x")
    print(f"  old pure ranking / pool query {r_ms / q_ms:9.1f}x")
    print(f"  answers of both paths identical on {len(old_bodies)} grids")
    print(f"(total {time.perf_counter() - started:.0f} s)")


if __name__ == "__main__":
    main()
