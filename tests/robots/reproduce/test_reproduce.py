"""The papers' experiments in --quick mode: each command runs, prints the paper beside ours
and writes its JSON and PNG; the play simulator behaves as seed 001's model assumes."""

from __future__ import annotations

import json
import math

import pytest
from django.core.management import CommandError, call_command

from crowdplatform.labels.matching_rate import estimate_cm
from robots.reproduce import EXPERIMENTS, run
from robots.reproduce.base import Outcome, Row, format_table
from robots.reproduce.play import PlayConfig, Request, simulate

NAMES = sorted(EXPERIMENTS)


@pytest.mark.parametrize("name", NAMES)
def test_each_experiment_runs_quick_and_writes_its_figure(name, tmp_path):
    outcome = run(name, seed=1, quick=True, out_dir=tmp_path)
    assert outcome.name == name
    assert outcome.rows, "an experiment with no figure to compare"
    # at least one row sets a paper figure beside ours
    assert any(r.paper is not None and r.ours is not None for r in outcome.rows)
    data = json.loads((tmp_path / f"{name}.json").read_text())
    assert {"name", "title", "rows", "assumptions", "data"} <= data.keys()
    assert all({"metric", "paper", "ours", "difference"} <= r.keys() for r in data["rows"])
    pngs = [f for f in outcome.files if f.endswith(".png")]
    assert pngs and all(
        (tmp_path / p.rsplit("/", 1)[-1]).read_bytes()[:4] == b"\x89PNG" for p in pngs
    )
    table = format_table(outcome)
    assert "paper" in table and "ours" in table and "difference" in table


def test_table1s_wilson_interval_is_the_platforms_to_the_decimal(tmp_path):
    outcome = run("seed001-cm", seed=0, quick=True, out_dir=tmp_path)
    rows = {r.metric: r for r in outcome.rows}
    assert rows["Wilson 57 of 63, lower"].ours == 80.7
    assert rows["Wilson 57 of 63, upper"].ours == 95.6


def test_the_difference_column_is_ours_minus_the_papers():
    assert Row("m", 87, 100).difference == 13.0
    assert Row("m", True, False).difference is None
    assert Row("m", "sd", "vd").difference is None
    text = format_table(Outcome("x", "t", [Row("matches", 87, 100)]))
    assert "+13" in text


def _glove(players: int, seconds: float = 240.0) -> PlayConfig:
    return PlayConfig(
        attributes=["soft", "medium", "hard"],
        requests=[Request("a", "soft"), Request("b", "medium"), Request("c", "hard")],
        players=players,
        seconds=seconds,
    )


def test_matches_grow_with_the_crowd_as_eq_1_assumes():
    few = simulate(_glove(6), seed=3).total_matches()
    many = simulate(_glove(24), seed=3).total_matches()
    assert few > 0
    assert 2.5 < many / few < 6.0  # four times the players, about four times the matches


def test_a_request_not_in_the_game_is_never_matched_right_by_honest_players():
    cfg = PlayConfig(
        attributes=["cat", "dog", "car", "bus", "cup", "bowl", "apple", "pizza"],
        requests=[Request("x", "cat")],
        a_g=3,
        players=10,
        seconds=200.0,
        accuracy=1.0,
        accuracy_confusable=1.0,
    )
    result = simulate(cfg, seed=5)
    counts = result.counts("x")
    assert counts and set(counts) == {"cat"}  # only right matches, and some
    estimate = estimate_cm(result.windows)
    assert estimate is not None and math.isfinite(estimate.c_m) and estimate.c_m > 0


def test_the_command_refuses_an_unknown_name_and_names_the_choices():
    with pytest.raises(CommandError, match="seed001-glove"):
        call_command("reproduce", "seed009-fig1")


def test_the_command_prints_the_side_by_side_table(tmp_path, capsys):
    call_command("reproduce", "seed002-table1", "--quick", "--out", str(tmp_path))
    out = capsys.readouterr().out
    assert "outline, none: good" in out and "77.0%" in out  # the paper's 76.98 %, rounded
    assert (tmp_path / "seed002-table1.json").exists()


def test_a_harsher_crowd_is_reported_beside_the_calibrated_one(tmp_path):
    calibrated = run("seed002-table1", seed=2, quick=True, out_dir=tmp_path)
    harsh = run("seed002-table1", seed=2, quick=True, out_dir=tmp_path, crowd="harsh")
    assert (tmp_path / "harsh" / "seed002-table1.json").exists()
    assert "harsh crowd" in harsh.title

    def bad(outcome: Outcome) -> float:
        return next(r.ours for r in outcome.rows if r.metric == "outline, none: bad")

    assert bad(harsh) > bad(calibrated) + 5  # twice the careless workers show


def test_an_unknown_crowd_is_refused(tmp_path):
    with pytest.raises(KeyError, match="calibrated"):
        run("seed002-table1", quick=True, out_dir=tmp_path, crowd="angry")


@pytest.mark.django_db
def test_experiment_3_answered_through_compare_hits_gives_the_figure_from_the_database(
    tmp_path, capsys
):
    from hits.models import HIT, Assignment, Campaign

    call_command("reproduce", "seed000-fig8", "--quick", "--platform", "--out", str(tmp_path))
    campaign = Campaign.objects.get(kind="compare")
    pages = 5 * 8 * 2  # quick: 5 participants x 8 classes x 2 surveys
    assert HIT.objects.filter(campaign=campaign).count() == pages
    assert Assignment.objects.filter(hit__campaign=campaign, status="approved").count() == pages
    one = Assignment.objects.filter(hit__campaign=campaign).first()
    assert one.worker.username.startswith("study-participant-")
    assert set(one.answer["ratings"]) == {"d", "sd", "vd"}
    stored = json.loads((tmp_path / "seed000-fig8.json").read_text())
    assert stored["data"]["answered_on"] == "platform"
    in_code = run("seed000-fig8", quick=True, out_dir=tmp_path / "code")
    assert in_code.data["representation"]["mean"] == stored["data"]["representation"]["mean"]


def test_only_experiment_3_can_be_answered_on_the_platform():
    with pytest.raises(CommandError, match="seed000-fig8"):
        call_command("reproduce", "seed001-glove", "--platform")
