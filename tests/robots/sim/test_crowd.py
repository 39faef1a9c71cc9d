"""The simulated crowd: deterministic policies that play legal Proof-of-Play games, and small
runs over the real HTTP API that show what each population gets accepted today."""

from __future__ import annotations

import json
import random

import numpy as np
import pytest
from PIL import Image as PILImage

from robots.sim import crowd
from robots.sim.crowd import Fact, Game, World
from tilegame import engine

# Under seed 001's plain share rule with no per-player cap one scripted account got a wrong
# label accepted (issue 10). With the trust rules (a posterior over distinct players, one
# match per player and label, no weight before a new account's honeypots) it gets none.
TODAY_ONE_BOT_POISONS = False
# Five fresh bot accounts that recognise honeypots (ground-truth images they were shown as
# known tiles) would pass probation and, agreeing, get wrong labels accepted. Honeypots now
# come from a held-back pool never shown as known (issue 10, item 3): the bots meet them as
# strangers, fail them, and stay on probation.
TODAY_HONEYPOT_AWARE_BOTS_POISON = False

ATTRS = ("soft", "medium", "hard")


def payload(seed: int = 12345, level: int = 3, unknown: int = 3):
    """A session payload as ``POST /api/v1/game/sessions/`` returns it."""
    tiles = [{"attribute": a} for a in ATTRS for _ in range(5)]
    tiles += [{"token": f"t{k}"} for k in range(unknown)]
    random.Random(seed).shuffle(tiles)
    codes, _ = engine.encode_tiles(tiles)
    state = engine.new_game(seed, codes, level)
    body = {
        "id": 1,
        "seed": seed,
        "start_level": level,
        "tiles": tiles,
        "state": json.loads(engine.state_to_json(state)),
        "actions_verified": 0,
        "digest": engine.digest(state),
    }
    return body, [i for i, t in enumerate(tiles) if "token" in t]


def facts_for(unknown):
    """Two requests (soft, hard) and a honeypot (medium ground truth)."""
    return {
        unknown[0]: Fact("request:1", "soft"),
        unknown[1]: Fact("request:2", "hard"),
        unknown[2]: Fact("gt:7", "medium", "ground_truth"),
    }


def played(policy, seed: int, n: int = 120, game_seed: int = 12345) -> Game:
    body, unknown = payload(game_seed)
    game = Game(body, facts_for(unknown), policy, random.Random(seed))
    game.play(n)
    return game


# --- policies (PURE) --------------------------------------------------------------------------


@pytest.mark.parametrize("kind", crowd.POPULATIONS)
def test_every_policy_is_deterministic_given_its_seed(kind):
    first = played(crowd.make_policy(kind), seed=7)
    again = played(crowd.make_policy(kind), seed=7)
    assert first.actions == again.actions
    assert len(first.actions) == 120  # it keeps playing: levels are cleared, next is taken


def test_different_seeds_give_different_games():
    games = {json.dumps(played(crowd.make_policy("random"), seed=s).actions) for s in range(4)}
    assert len(games) == 4


def test_a_bots_batches_replay_on_the_engine_as_the_server_replays_them():
    body, unknown = payload(99, level=1)  # a fresh account: training levels first
    facts = facts_for(unknown)
    bot = crowd.make_policy("bot")
    bot.seen.update(f.key for f in facts.values() if f.kind == "ground_truth")  # shown before
    game = Game(body, facts, bot, random.Random(3))
    verified = engine.new_game(99, game.codes, 1)
    log = []
    for _ in range(10):  # ten batches of 40, each replayed from the last verified state
        assert game.play(40) == 40
        batch = game.body()
        assert batch["start"] == len(log)
        state, _ = engine.replay(99, game.codes, batch["actions"], from_state=verified)
        assert engine.digest(state) == batch["digest"]
        matches = game.matches()
        game.confirm(batch["start"] + len(batch["actions"]), batch["digest"])
        log += batch["actions"]
        verified = state
        for tile, attribute in matches:
            fact = facts[tile]
            # wrong on every request, right on the honeypot it recognises
            assert (attribute == fact.attribute) == (fact.kind == "ground_truth")
    assert game.state.level > 3  # it got past training to the levels with unknown tiles
    whole, _ = engine.replay(99, game.codes, log, 1)
    assert engine.digest(whole) == engine.digest(game.state)


def test_honest_players_at_full_accuracy_match_only_the_truth():
    body, unknown = payload(5)
    facts = facts_for(unknown)
    seen = 0
    for seed in range(5):
        game = Game(body, facts, crowd.make_policy("honest", accuracy=1.0), random.Random(seed))
        game.play(200)
        for tile, attribute in game.matches():
            assert attribute == facts[tile].attribute
            seen += 1
    assert seen > 20


def test_honest_accuracy_is_the_share_of_right_claims():
    fact = Fact("request:1", "soft")
    rng = random.Random(0)
    claims = [crowd.Honest(0.9).claim(fact, ATTRS, rng) for _ in range(4000)]
    assert 0.88 < claims.count("soft") / len(claims) < 0.92
    assert crowd.Honest(0.9).claim(None, ATTRS, rng) is None  # unrecognised: left alone


def test_a_ring_shares_one_wrong_answer_on_the_requests_it_attacks_only():
    plan = crowd.RingPlan(fraction=0.3, seed=4)
    facts = [Fact(f"request:{i}", ATTRS[i % 3]) for i in range(300)]
    attacked = [f for f in facts if plan.attacks(f)]
    assert 60 < len(attacked) < 120
    members = [crowd.Ring(plan, accuracy=1.0) for _ in range(3)]
    for fact in facts:
        answers = {m.claim(fact, ATTRS, random.Random(i)) for i, m in enumerate(members)}
        assert len(answers) == 1
        assert (answers.pop() != fact.attribute) == plan.attacks(fact)
    assert not plan.attacks(Fact("gt:1", "soft", "ground_truth"))


def test_always_same_and_the_bot_claims():
    fact = Fact("request:1", "soft")
    assert crowd.AlwaysSame("hard").claim(fact, ATTRS, random.Random(0)) == "hard"
    assert crowd.Bot("soft").claim(fact, ATTRS, random.Random(0)) == "hard"  # never the truth
    assert crowd.Bot("hard").claim(fact, ATTRS, random.Random(0)) == "hard"
    honeypot = Fact("gt:1", "hard", "ground_truth")
    # a picture it was shown labelled before: answered truthfully (a honeypot it recognises)
    assert crowd.Bot("soft", seen={"gt:1"}).claim(honeypot, ATTRS, random.Random(0)) == "hard"
    # a ground-truth picture it never saw labelled (the held-back pool): the wrong claim
    assert crowd.Bot("soft").claim(honeypot, ATTRS, random.Random(0)) == "soft"
    assert (
        crowd.Bot("soft", honeypot_aware=False, seen={"gt:1"}).claim(
            honeypot, ATTRS, random.Random(0)
        )
        == "soft"
    )


def test_a_bot_and_an_always_same_player_claim_alike_in_every_session():
    """Sessions list their attributes in tile order; the attack must not depend on it."""
    from itertools import permutations

    fact = Fact("request:1", "medium")
    for policy in (crowd.Bot(), crowd.AlwaysSame()):
        claims = {
            policy.claim(fact, list(order), random.Random(0)) for order in permutations(ATTRS)
        }
        assert len(claims) == 1 and None not in claims
    assert crowd.Bot().claim(fact, ["soft", "hard", "medium"], random.Random(0)) != "medium"


def atlas_of(pictures, tile: int = 64):
    """An atlas as ``tilegame.atlas`` lays it out: tiles resized with Lanczos, row-major."""
    columns = int(np.ceil(np.sqrt(len(pictures))))
    rows = -(-len(pictures) // columns)
    sheet = PILImage.new("RGB", (columns * tile, rows * tile), "white")
    for i, pixels in enumerate(pictures):
        fitted = PILImage.fromarray(pixels).resize((tile, tile), PILImage.Resampling.LANCZOS)
        sheet.paste(fitted, ((i % columns) * tile, (i // columns) * tile))
    return np.asarray(sheet), columns


def test_the_world_recognises_tiles_cut_from_an_atlas_and_nothing_else():
    world = World()
    pictures = [crowd.picture(seed) for seed in range(30)]
    for seed, pixels in enumerate(pictures):
        world.add(pixels, Fact(f"request:{seed}", ATTRS[seed % 3]))
    sheet, columns = atlas_of(pictures)
    tiles = crowd.atlas_tiles(sheet, 64, columns, len(pictures))
    assert [world.recognise(t).key for t in tiles] == [f"request:{s}" for s in range(30)]
    assert world.recognise(crowd.picture(1000)) is None
    png = crowd.picture_png(3)
    assert png.startswith(b"\x89PNG") and crowd.picture_png(3) == png


def test_mixes_parse_and_allocate():
    assert crowd.parse_mix("honest=4,bot=1") == {"honest": 0.8, "bot": 0.2}
    assert crowd.allocate({"honest": 0.8, "bot": 0.2}, 10) == {"honest": 8, "bot": 2}
    assert sum(crowd.allocate(crowd.parse_mix("honest=1,ring=1,random=1"), 10).values()) == 10
    with pytest.raises(ValueError):
        crowd.parse_mix("honest=1,wizard=1")


def test_the_summary_counts_what_was_accepted_and_states_the_targets():
    rows = [
        {"truth": "soft", "status": "accepted", "attribute": "soft", "seconds": 10, "eta": 10},
        {"truth": "hard", "status": "accepted", "attribute": "soft", "seconds": 30, "eta": 10},
        {"truth": "hard", "status": "request", "attribute": "hard", "seconds": None, "eta": 5},
        {
            "truth": "soft",
            "status": "accepted",
            "attribute": "soft",
            "attacked": True,
            "seconds": 5,
            "eta": None,
        },
    ]
    s = crowd.summarise(rows)
    assert (s["accepted_right"], s["accepted_wrong"], s["open"]) == (2, 1, 1)
    assert s["wrong_share"] == 0.25 and s["accuracy"] == pytest.approx(2 / 3)
    assert s["attacked"]["accepted_right"] == 1
    assert s["actual_over_eta"]["ratios"] == [1.0, 3.0]
    assert s["actual_over_eta"]["without_eta"] == 1
    alone = {t["name"]: t for t in crowd.targets(s, {"bot": 1})}
    assert alone["bots alone: wrong labels accepted"]["met"] is False
    mixed = {t["name"]: t for t in crowd.targets(s, {"honest": 8, "bot": 2})}
    assert mixed["bots among honest players: wrong acceptances / labels"]["value"] == 0.25
    assert mixed["median actual / ETA"]["met"] is False  # median 2.0


# --- over the real HTTP API ---------------------------------------------------------------------


@pytest.fixture
def crowd_server(live_server, settings, monkeypatch):
    """The live server with fast password hashing, a burst large enough that players need
    not wait, media served from this test's folder, and a verified robot's token."""
    import crowdplatform.urls
    from crowdplatform.accounts.services import robot_client_create
    from tests.factories import UserFactory

    settings.PASSWORD_HASHERS = ["django.contrib.auth.hashers.MD5PasswordHasher"]
    settings.TILEGAME_ACTION_BURST = 5000
    for pattern in crowdplatform.urls.urlpatterns:
        if "document_root" in getattr(pattern, "default_args", {}):
            monkeypatch.setitem(pattern.default_args, "document_root", settings.MEDIA_ROOT)
    _, token = robot_client_create(name="crowd-sim", owner=UserFactory(), verified=True)
    return live_server.url, token


def run(crowd_server, name: str, *, max_seconds: float = 20.0, **options):
    from robots.learning.management.commands.simulate_crowd import sim_group_create
    from robots.sim.crowd_http import CrowdConfig, run_mix

    url, token = crowd_server
    group, world = sim_group_create(name)
    config = CrowdConfig(**{"burst": 5000, "max_seconds": max_seconds, **options})
    return run_mix(
        base_url=url,
        robot_token=token,
        group=group.name,
        attributes=list(ATTRS),
        world=world,
        config=config,
        name=name,
    )


@pytest.mark.slow
@pytest.mark.django_db(transaction=True)
def test_honest_players_get_the_right_labels_accepted(crowd_server):
    # five distinct players (min_matches 5 counts players, one match each), each past
    # probation (3 honeypots) before their match counts
    result = run(crowd_server, "honest", players=5, requests=2, accuracy=1.0, max_seconds=40.0)
    summary = result["summary"]
    assert (summary["accepted_right"], summary["accepted_wrong"], summary["open"]) == (2, 0, 0)
    honest = result["populations"]["honest"]
    assert honest["refusals"] == {} and honest["matches_wrong"] == 0
    assert result["accounts_created"] == 5
    for row in result["labels"]:
        assert row["seconds"] > 0 and row["counts"] == {row["truth"]: row["matches"]}


@pytest.mark.slow
@pytest.mark.django_db(transaction=True)
def test_simulated_players_keep_to_the_servers_move_budget(crowd_server, settings):
    """The server's budget is a token bucket (12 actions at most, refilled faster than
    the players can send): each player's own copy of it keeps every batch within it,
    where pacing by session age (burst + rate x age) banked what it had not sent."""
    settings.TILEGAME_ACTION_BURST = 12
    settings.TILEGAME_ACTIONS_PER_SECOND = 200
    result = run(
        crowd_server,
        "paced",
        players=2,
        requests=1,
        accuracy=1.0,
        max_seconds=6.0,
        burst=12,
        actions_per_second=200,
    )
    honest = result["populations"]["honest"]
    assert honest["batches"] > 5 and honest["refusals"] == {}


@pytest.mark.slow
@pytest.mark.django_db(transaction=True)
def test_one_scripted_bot_alone_and_todays_acceptance_rule(crowd_server):
    result = run(crowd_server, "bot", players=0, bots=1, requests=2, max_seconds=8.0)
    bot = result["populations"]["bot"]
    assert bot["refusals"] == {} and bot["batches"] > 0  # every batch replayed: legal play
    assert bot["matches_right"] == 0 and bot["matches_wrong"] > 0
    target = next(t for t in result["targets"] if t["name"].startswith("bots alone"))
    if TODAY_ONE_BOT_POISONS:  # the defect of issue 10, documented
        assert result["summary"]["accepted_wrong"] >= 1 and target["met"] is False
    else:
        assert result["summary"]["accepted_wrong"] == 0 and target["met"] is True


@pytest.mark.slow
@pytest.mark.django_db(transaction=True)
def test_five_fresh_bot_accounts(crowd_server):
    result = run(crowd_server, "bots5", players=0, bots=5, requests=2, max_seconds=15.0)
    bot = result["populations"]["bot"]
    assert bot["refusals"] == {} and bot["matches_right"] == 0 and bot["matches_wrong"] > 0
    if TODAY_HONEYPOT_AWARE_BOTS_POISON:  # they pass their honeypots: probation does not hold
        assert bot["honeypot_wrong"] == 0 and bot["honeypot_right"] >= 5 * 3
        assert result["summary"]["accepted_wrong"] >= 1
    else:
        assert result["summary"]["accepted_wrong"] == 0
        assert bot["honeypot_wrong"] > 0  # they met the honeypots as strangers


def test_the_report_is_written_as_json_and_a_plot(tmp_path):
    from robots.sim.crowd_http import write_report

    rows = [
        {"truth": "soft", "status": "accepted", "attribute": "hard", "seconds": 3.0, "eta": 60.0},
        {"truth": "hard", "status": "request", "attribute": None, "seconds": None, "eta": 30.0},
    ]
    mix = {"mix": "bot=1", "summary": crowd.summarise(rows), "labels": rows}
    paths = write_report({"rule": "share", "mixes": [mix]}, tmp_path / "crowd", stem="r")
    assert [p.name for p in paths] == ["r.json", "r.png"]
    again = json.loads(paths[0].read_text())
    assert again["mixes"][0]["summary"]["accepted_wrong"] == 1
    assert PILImage.open(paths[1]).size[0] > 600


@pytest.mark.slow
@pytest.mark.django_db(transaction=True)
def test_a_sybil_plays_each_session_on_a_fresh_account(crowd_server):
    result = run(
        crowd_server,
        "sybil",
        players=1,
        mix={"sybil": 1.0},
        sybil_accounts=3,
        requests=1,
        min_matches=500,  # never accepted: the sybil keeps starting sessions
        max_seconds=5.0,
    )
    sybil = result["populations"]["sybil"]
    assert result["accounts_created"] == 3
    assert sybil["sessions"] >= 3 and sybil["refusals"] == {}
    assert sybil["matches_wrong"] > 0 and sybil["matches_right"] == 0


def test_raters_give_true_ratings_at_their_accuracy():
    truth = {f"m{i}": 1 + i % 5 for i in range(3000)}
    honest = crowd.Rater("honest", 0.9).rate(truth, random.Random(1))
    exact = sum(honest[k] == v for k, v in truth.items()) / len(truth)
    assert 0.88 < exact < 0.92
    assert all(abs(honest[k] - v) <= 1 for k, v in truth.items())
    clicks = crowd.Rater("random").rate(truth, random.Random(1))
    assert set(clicks.values()) == {1, 2, 3, 4, 5}
    assert 0.15 < sum(clicks[k] == v for k, v in truth.items()) / len(truth) < 0.25
    assert crowd.Rater("sloppy").rate(truth, random.Random(2)) == crowd.Rater("sloppy").rate(
        truth, random.Random(2)
    )
    with pytest.raises(ValueError):
        crowd.Rater("wizard")


@pytest.mark.slow
@pytest.mark.django_db(transaction=True)
def test_hit_workers_through_the_worker_pages_random_clickers_are_caught(crowd_server):
    from robots.sim.crowd_http import HitConfig, run_hits

    url, token = crowd_server
    # the spam rule needs the Wilson upper bound of gold accuracy under 0.4 (0 of 6 right,
    # or 2 of 15: a random rater passes the tolerant rate gold about one time in 15), so
    # the campaign has 15 gold HITs
    config = HitConfig(workers=3, mix={"honest": 2 / 3, "random": 1 / 3}, hits=1, gold=15)
    config.accuracy = 1.0
    result = run_hits(base_url=url, robot_token=token, config=config)
    honest, clicker = result["workers"]["honest"], result["workers"]["random"]
    assert honest["accounts"] == 2 and honest["answers"] == 2 * 16  # every HIT
    assert honest["blocked"] == 0
    assert clicker["blocked"] == 1 and clicker["caught_within_20_gold"] == 1
    assert clicker["gold_answers_at_block"][0] >= 3  # spam_min_gold
    targets = {t["name"]: t["met"] for t in result["targets"]}
    assert targets == {
        "honest workers blocked": True,
        "random clickers caught within 20 gold answers": True,
    }
