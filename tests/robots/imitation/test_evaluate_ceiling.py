"""The evaluation command with --generator, --specified, --quick and the ceiling row."""

import pytest

from robots.imitation.evaluate import METRICS, format_table, learning_curves, main
from robots.imitation.features import extract_features
from robots.imitation.synthetic import generate
from robots.sim.crowd_demos import accuracy_ceiling


def ceiling_row(text):
    row = next(line for line in text.splitlines() if line.startswith("ceiling "))
    return [float(v) for v in row.split()[1:]]


def test_quick_procedural_run_prints_curves_and_the_ceiling(tmp_path, capsys):
    out = tmp_path / "eval.png"
    argv = ["--generator", "procedural", "--quick", "--sizes", "25", "100", "--splits", "2"]
    assert main([*argv, "--no-progress", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "procedural" in text and "full specification" in text
    rows = [line.split() for line in text.splitlines() if line.split()[:1] in (["25"], ["100"])]
    assert len(rows) == 2 and all(len(r) == 1 + len(METRICS) for r in rows)
    ceiling = ceiling_row(text)
    assert len(ceiling) == len(METRICS) and all(0.0 < v <= 1.0 for v in ceiling)
    means = [float(cell.split("±")[0]) for cell in rows[-1][1:]]
    assert all(m <= c + 0.1 for m, c in zip(means, ceiling, strict=True))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_partial_specification_lowers_the_ceiling(tmp_path, capsys):
    base = ["--generator", "procedural", "--n-per-class", "15", "--sizes", "40", "--splits", "1"]
    main([*base, "--no-progress", "--out", str(tmp_path / "a.png")])
    full = ceiling_row(capsys.readouterr().out)
    main([*base, "--specified", "partial", "--no-progress", "--out", str(tmp_path / "b.png")])
    partial = ceiling_row(capsys.readouterr().out)
    all_four = METRICS.index("all four")
    assert partial[all_four] < full[all_four] - 0.3
    assert partial[METRICS.index("class")] == pytest.approx(full[METRICS.index("class")], abs=0.1)


def test_partial_needs_the_procedural_generator(capsys):
    with pytest.raises(SystemExit):
        main(["--specified", "partial", "--no-progress"])
    assert "procedural" in capsys.readouterr().err


def test_table_without_ceiling_is_unchanged_and_with_it_gains_one_row():
    data = generate(10, random_state=0, generator="procedural")
    curves = learning_curves(
        extract_features(data.grids), data.classes, data.parts, [30], n_splits=1
    )
    plain = format_table(curves)
    ceiling = accuracy_ceiling(data.classes, data.parts, data.oracle)
    with_ceiling = format_table(curves, ceiling)
    assert with_ceiling.startswith(plain) and with_ceiling.count("\n") == plain.count("\n") + 1
    assert "ceiling" not in plain
