"""The learning-curve evaluation: table, curves and PNG on small settings."""

import io

import numpy as np

from robots.imitation.evaluate import METRICS, ProgressLine, learning_curves, main
from robots.imitation.features import extract_features
from robots.imitation.synthetic import make_demonstrations


def test_curves_improve_with_more_training_data():
    grids, classes, parts = make_demonstrations(30, random_state=0)
    curves = learning_curves(extract_features(grids), classes, parts, [10, 200, 10_000], n_splits=3)
    assert curves["sizes"].tolist() == [10, 200]  # 10_000 exceeds the training split
    for name in METRICS:
        assert curves["scores"][name].shape == (3, 2)
        assert np.all((curves["scores"][name] >= 0) & (curves["scores"][name] <= 1))
    assert curves["scores"]["class"][:, 1].mean() > curves["scores"]["class"][:, 0].mean()
    assert np.all(curves["scores"]["all four"] <= curves["scores"]["red"] + 1e-12)


def test_command_prints_the_table_and_writes_a_png(tmp_path, capsys):
    out = tmp_path / "plots" / "eval.png"
    assert (
        main(["--n-per-class", "12", "--sizes", "20", "60", "--splits", "2", "--out", str(out)])
        == 0
    )
    captured = capsys.readouterr()
    text = captured.out
    # progress on stderr (not a terminal here: one line per tenth), ending with all 4 fits
    assert captured.err.strip().splitlines()[-1].startswith("goal-model fits: 4/4 (100 %)")
    assert "goal-model" not in text
    assert "synthetic" in text
    header = next(line for line in text.splitlines() if line.strip().startswith("train"))
    for name in METRICS:
        assert name in header
    rows = [line.split() for line in text.splitlines() if line.split()[:1] in (["20"], ["60"])]
    assert len(rows) == 2 and all(len(r) == 1 + len(METRICS) and "±" in r[1] for r in rows)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_progress_line_is_short_in_logs_and_rewritten_on_a_terminal():
    log = io.StringIO()
    progress = ProgressLine(1000, "fits", stream=log)
    for done in range(1, 1001):
        progress(done)
    lines = log.getvalue().splitlines()
    assert len(lines) == 11 and lines[-1].startswith("fits: 1000/1000 (100 %)")

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    tty = Terminal()
    progress = ProgressLine(3, "fits", stream=tty)
    for done in (1, 2, 3):
        progress(done)
    assert tty.getvalue().count("\r") == 3 and tty.getvalue().endswith("left\n")


def test_no_progress_flag_keeps_stderr_quiet(tmp_path, capsys):
    out = tmp_path / "eval.png"
    argv = ["--n-per-class", "6", "--sizes", "20", "--splits", "1", "--out", str(out)]
    assert main([*argv, "--no-progress"]) == 0
    assert capsys.readouterr().err == "" and out.exists()
