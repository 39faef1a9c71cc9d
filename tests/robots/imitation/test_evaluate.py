"""The learning-curve evaluation: table, curves and PNG on small settings."""

import numpy as np

from robots.imitation.evaluate import METRICS, learning_curves, main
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
    text = capsys.readouterr().out
    assert "synthetic" in text
    header = next(line for line in text.splitlines() if line.strip().startswith("train"))
    for name in METRICS:
        assert name in header
    rows = [line.split() for line in text.splitlines() if line.split()[:1] in (["20"], ["60"])]
    assert len(rows) == 2 and all(len(r) == 1 + len(METRICS) and "±" in r[1] for r in rows)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
