"""Goal model: ML tables, exact marginals and MPE against brute-force enumeration."""

import itertools
import json

import numpy as np
import pytest

from robots.imitation.features import extract_features
from robots.imitation.goal_model import GoalModel, NotFittedError, parse_missing

N_PARTS = (2, 3, 1, 2)


def random_model(rng, n_classes=3, n_parts=N_PARTS, n_kept=6):
    """A fitted-looking model whose tables are set directly (random, normalised)."""

    def log_rows(shape):
        t = rng.random(shape) + 0.05
        return np.log(t / t.sum(axis=-1, keepdims=True))

    m = GoalModel(alpha=1.0)
    m.classes_ = np.array([f"class{i}" for i in range(n_classes)])
    m.class_log_prior_ = log_rows(n_classes)
    m.part_names_ = [np.array([f"p{k}_{j}" for j in range(p)]) for k, p in enumerate(n_parts)]
    m.part_log_prob_ = [log_rows((n_classes, p)) for p in n_parts]
    m.kept_features_ = [np.sort(rng.choice(529, n_kept, replace=False)) for _ in n_parts]
    m.feature_log_prob_ = [log_rows((p, n_kept)) for p in n_parts]
    m.n_samples_fit_ = 0
    return m


def brute_force(model, feats, missing=()):
    """Enumerate every (c, p_1..p_4) and return the normalised joint per sample."""
    out = []
    for f in feats:
        table = {}
        for c in range(len(model.classes_)):
            for ps in itertools.product(*[range(len(n)) for n in model.part_names_]):
                logp = model.class_log_prior_[c]
                for k, p in enumerate(ps):
                    logp += model.part_log_prob_[k][c, p]
                    if k not in missing:
                        kept = model.kept_features_[k]
                        logp += f[k, kept] @ model.feature_log_prob_[k][p]
                table[(c, *ps)] = logp
        logs = np.array(list(table.values()))
        probs = np.exp(logs - logs.max())
        out.append(dict(zip(table, probs / probs.sum(), strict=True)))
    return out


def random_features(rng, n):
    return rng.integers(0, 4, (n, 4, 529))


@pytest.mark.parametrize("missing", [(), (1,), (0, 3), (0, 1, 2, 3)])
def test_marginals_match_brute_force(missing):
    rng = np.random.default_rng(sum(missing) + 10 * len(missing))
    model = random_model(rng)
    feats = random_features(rng, 5)
    got = model.predict_proba_features(feats, missing=missing)
    for i, joint in enumerate(brute_force(model, feats, missing)):
        want_c = np.zeros(len(model.classes_))
        want_p = [np.zeros(len(n)) for n in model.part_names_]
        for (c, *ps), pr in joint.items():
            want_c[c] += pr
            for k, p in enumerate(ps):
                want_p[k][p] += pr
        np.testing.assert_allclose(got["class"][i], want_c, rtol=1e-9, atol=1e-12)
        for k in range(4):
            np.testing.assert_allclose(got["parts"][k][i], want_p[k], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("missing", [(), (2,), ("red", "blue")])
def test_mpe_matches_brute_force(missing):
    rng = np.random.default_rng(7 + len(missing))
    model = random_model(rng)
    feats = random_features(rng, 6)
    mask = parse_missing(missing)
    idx_missing = tuple(np.flatnonzero(mask))
    got = model.mpe_features(feats, missing=missing)
    for i, joint in enumerate(brute_force(model, feats, idx_missing)):
        (c, *ps), pr = max(joint.items(), key=lambda kv: kv[1])
        assert got[i]["class"] == model.classes_[c]
        assert got[i]["parts"] == [model.part_names_[k][p] for k, p in enumerate(ps)]
        assert got[i]["log_prob"] == pytest.approx(np.log(pr), rel=1e-9)


def test_missing_part_marginal_is_class_posterior_times_part_given_class():
    rng = np.random.default_rng(3)
    model = random_model(rng)
    feats = random_features(rng, 4)
    got = model.predict_proba_features(feats, missing=[1])
    want = got["class"] @ np.exp(model.part_log_prob_[1])
    np.testing.assert_allclose(got["parts"][1], want, rtol=1e-10)
    # the class posterior no longer depends on the hidden colour's features
    feats2 = feats.copy()
    feats2[:, 1] = rng.integers(0, 9, (4, 529))
    again = model.predict_proba_features(feats2, missing=["yellow"])
    np.testing.assert_allclose(again["class"], got["class"], rtol=1e-12)


def test_every_colour_missing_gives_the_prior():
    rng = np.random.default_rng(4)
    model = random_model(rng)
    got = model.predict_proba_features(random_features(rng, 2), missing=range(4))
    np.testing.assert_allclose(got["class"][0], np.exp(model.class_log_prior_))


def test_parse_missing_accepts_indices_and_names_only():
    assert parse_missing(()).tolist() == [False] * 4
    assert parse_missing([0, "Blue", np.int64(2)]).tolist() == [True, False, True, True]
    assert parse_missing("yellow").tolist() == [False, True, False, False]
    for bad in ([4], ["purple"], [True], [1.0]):
        with pytest.raises(ValueError, match="missing colour"):
            parse_missing(bad)


# ---------------------------------------------------------------- fitting
def tiny_data():
    g = np.zeros((4, 9, 9), dtype=int)
    g[0, 0:2, 0:2] = 1  # red square, yellow line
    g[0, 5, 2:6] = 2
    g[1, 3:5, 3:5] = 1
    g[1, 7, 1:4] = 2
    g[2, 0, 0:4] = 1  # red line, green dot
    g[2, 4, 4] = 3
    g[3, 8, 3:8] = 1
    g[3, 1, 1] = 3
    classes = np.array(["box", "box", "stick", "stick"])
    parts = np.array(
        [["lid", "base", "", ""], ["lid", "base", "", ""], ["rod", "", "tip", ""],
         ["rod", "", "tip", ""]]
    )  # fmt: skip
    return g.reshape(4, 81), classes, parts


def test_fit_tables_are_smoothed_maximum_likelihood():
    grids, classes, parts = tiny_data()
    m = GoalModel(alpha=0.5).fit(grids, classes, parts)
    assert m.classes_.tolist() == ["box", "stick"]
    assert m.part_names_[0].tolist() == ["lid", "rod"] and m.part_names_[3].tolist() == [""]
    np.testing.assert_allclose(np.exp(m.class_log_prior_), [0.5, 0.5])
    # P(red = lid | box) = (2 + 0.5) / (2 + 0.5 * 2)
    np.testing.assert_allclose(np.exp(m.part_log_prob_[0][0]), [2.5 / 3, 0.5 / 3])
    feats = extract_features(grids)
    for k in range(4):
        kept = m.kept_features_[k]
        assert set(kept) == set(np.flatnonzero(feats[:, k].sum(axis=0)))
        for p, name in enumerate(m.part_names_[k]):
            counts = feats[parts[:, k] == name, k][:, kept].sum(axis=0)
            want = np.log((counts + 0.5) / (counts.sum() + 0.5 * len(kept)))
            np.testing.assert_allclose(m.feature_log_prob_[k][p], want)
    assert m.score(grids, classes) == 1.0
    assert [e["class"] for e in m.mpe(grids)] == classes.tolist()


def test_feature_tables_equal_sklearn_multinomial_nb():
    naive_bayes = pytest.importorskip("sklearn.naive_bayes")
    grids, classes, parts = tiny_data()
    m = GoalModel(alpha=0.3).fit(grids, classes, parts)
    feats = extract_features(grids)
    for k in range(3):
        nb = naive_bayes.MultinomialNB(alpha=0.3).fit(feats[:, k, m.kept_features_[k]], parts[:, k])
        assert nb.classes_.tolist() == m.part_names_[k].tolist()
        np.testing.assert_allclose(m.feature_log_prob_[k], nb.feature_log_prob_, atol=1e-12)


def test_unseen_features_and_parts_keep_probabilities_finite():
    grids, classes, parts = tiny_data()
    novel = np.zeros(81, dtype=int)
    novel[[10, 20, 30, 40, 50, 60, 70]] = 4  # a blue diagonal: never seen in training
    novel[[0, 1, 9]] = 1
    for prune in (True, False):
        m = GoalModel(alpha=1.0, prune=prune).fit(grids, classes, parts)
        logs = m.predict_log_proba(novel)
        assert np.all(np.isfinite(logs["class"]))
        assert all(np.all(np.isfinite(p)) for p in logs["parts"])
        # a part never seen with a class still has a (small) probability
        assert np.all(np.isfinite(m.part_log_prob_[0])) and np.all(m.part_log_prob_[0] < 0)
    m = GoalModel(alpha=1.0, prune=False).fit(grids, classes, parts)
    feats = extract_features(grids)
    unseen = np.flatnonzero(feats[:, 0].sum(axis=0) == 0)
    lid = feats[parts[:, 0] == "lid", 0].sum()
    np.testing.assert_allclose(m.feature_log_prob_[0][0, unseen], np.log(1 / (lid + 529)))


def test_larger_alpha_flattens_every_table():
    grids, classes, parts = tiny_data()
    sharp = GoalModel(alpha=0.01).fit(grids, classes, parts)
    flat = GoalModel(alpha=100.0).fit(grids, classes, parts)
    assert np.ptp(flat.part_log_prob_[0]) < np.ptp(sharp.part_log_prob_[0])
    assert np.ptp(flat.feature_log_prob_[0]) < np.ptp(sharp.feature_log_prob_[0])
    p_sharp = sharp.predict_proba(grids)["class"].max(axis=1)
    p_flat = flat.predict_proba(grids)["class"].max(axis=1)
    assert np.all(p_flat < p_sharp)


def test_bad_inputs_raise_value_errors():
    grids, classes, parts = tiny_data()
    with pytest.raises(ValueError, match="alpha"):
        GoalModel(alpha=0).fit(grids, classes, parts)
    with pytest.raises(ValueError, match="parts"):
        GoalModel().fit(grids, classes, parts[:, :3])
    with pytest.raises(ValueError, match="classes"):
        GoalModel().fit(grids, classes[:3], parts)
    with pytest.raises(NotFittedError):
        GoalModel().predict_proba(grids)


def test_json_round_trip_predicts_the_same():
    grids, classes, parts = tiny_data()
    m = GoalModel(alpha=0.7).fit(grids, classes, parts)
    text = json.dumps(m.to_dict(), allow_nan=False)
    back = GoalModel.from_dict(json.loads(text))
    assert (back.alpha, back.prune, back.n_samples_fit_) == (0.7, True, 4)
    a, b = m.predict_proba(grids, missing=[2]), back.predict_proba(grids, missing=[2])
    np.testing.assert_array_equal(a["class"], b["class"])
    for k in range(4):
        np.testing.assert_array_equal(a["parts"][k], b["parts"][k])
    assert m.mpe(grids) == back.mpe(grids)
    broken = json.loads(text)
    broken["feature_log_prob"][0] = broken["feature_log_prob"][0][:1]
    with pytest.raises(ValueError, match="shapes"):
        GoalModel.from_dict(broken)
    broken = json.loads(text)
    broken["class_log_prior"][0] = float("nan")
    with pytest.raises(ValueError, match="finite"):
        GoalModel.from_dict(broken)
    with pytest.raises(ValueError, match="version"):
        GoalModel.from_dict({**json.loads(text), "format_version": 99})


def test_accuracy_reports_class_parts_all_four_and_missing():
    grids, classes, parts = tiny_data()
    m = GoalModel(alpha=0.1).fit(grids, classes, parts)
    acc = m.accuracy(grids, classes, parts)
    assert acc["class"] == 1.0 and acc["parts"] == [1.0] * 4 and acc["all_four"] == 1.0
    # red and green are used: hiding either one is recovered from the other colours
    assert acc["missing"][0] == 1.0 and acc["missing"][2] == 1.0
    assert np.isnan(acc["missing"][3])  # blue is never used
    wrong = parts.copy()
    wrong[0, 0] = "rod"
    assert m.accuracy(grids, classes, wrong)["all_four"] == 0.75


# ------------------------------------------------ one pass, counts, memory-safe chunks
def dense_reference_tables(grids, classes, parts, alpha):
    """The previous implementation: dense int64 features, one-hot matrix products."""
    feats = extract_features(grids).astype(np.int64)

    def log_normalise(counts):
        smoothed = counts + alpha
        return np.log(smoothed) - np.log(smoothed.sum(axis=-1, keepdims=True))

    def onehot(labels, vocab):
        out = np.zeros((labels.shape[0], vocab.shape[0]))
        out[np.arange(labels.shape[0]), np.searchsorted(vocab, labels)] = 1.0
        return out

    vocab_c = np.unique(classes)
    oc = onehot(classes, vocab_c)
    tables = {"classes": vocab_c, "prior": log_normalise(oc.sum(axis=0)), "colours": []}
    for k in range(4):
        names = np.unique(parts[:, k])
        op = onehot(parts[:, k], names)
        f_k = feats[:, k, :].astype(np.float64)
        kept = np.flatnonzero(f_k.sum(axis=0) > 0)
        tables["colours"].append(
            (names, log_normalise(oc.T @ op), kept, log_normalise(op.T @ f_k[:, kept]))
        )
    return tables


def synthetic(n_per_class, seed):
    from robots.imitation.synthetic import make_demonstrations

    return make_demonstrations(n_per_class, random_state=seed)


def assert_same_tables(model, tables):
    assert model.classes_.tolist() == tables["classes"].tolist()
    np.testing.assert_allclose(model.class_log_prior_, tables["prior"], rtol=0, atol=1e-12)
    for k, (names, part_lp, kept, feat_lp) in enumerate(tables["colours"]):
        assert model.part_names_[k].tolist() == names.tolist()
        np.testing.assert_array_equal(model.kept_features_[k], kept)
        np.testing.assert_allclose(model.part_log_prob_[k], part_lp, rtol=0, atol=1e-12)
        np.testing.assert_allclose(model.feature_log_prob_[k], feat_lp, rtol=0, atol=1e-12)


@pytest.mark.parametrize("alpha", [1.0, 0.05])
def test_streaming_fit_gives_the_dense_reference_tables(alpha):
    grids, classes, parts = synthetic(140, seed=int(alpha * 100))  # > one fitting chunk
    model = GoalModel(alpha=alpha).fit(grids, classes, parts)
    assert_same_tables(model, dense_reference_tables(grids, classes, parts, alpha))
    from_features = GoalModel(alpha=alpha).fit_features(extract_features(grids), classes, parts)
    assert_same_tables(from_features, dense_reference_tables(grids, classes, parts, alpha))
    assert model.n_samples_fit_ == len(grids) == int(model.class_count_.sum())


def test_without_equals_refitting_on_the_rest():
    grids, classes, parts = synthetic(40, seed=5)
    rng = np.random.default_rng(0)
    test = rng.random(len(grids)) < 0.25
    # make one class and one part name exist in the test rows only
    test |= classes == "snake"
    full = GoalModel(alpha=0.5).fit(grids, classes, parts)
    held_out = full.without(grids[test], classes[test], parts[test])
    refit = GoalModel(alpha=0.5).fit(grids[~test], classes[~test], parts[~test])
    assert "snake" not in held_out.classes_
    assert any(len(h) < len(f) for h, f in zip(held_out.part_names_, full.part_names_, strict=True))
    assert held_out.n_samples_fit_ == int((~test).sum())
    assert_same_tables(
        held_out, dense_reference_tables(grids[~test], classes[~test], parts[~test], 0.5)
    )
    for k in range(4):
        np.testing.assert_array_equal(held_out.feature_log_prob_[k], refit.feature_log_prob_[k])
    assert held_out.mpe(grids[test][:20]) == refit.mpe(grids[test][:20])
    assert full.classes_.tolist().count("snake") == 1  # the full model is unchanged


def test_without_rejects_rows_that_were_not_trained_on():
    grids, classes, parts = tiny_data()
    m = GoalModel().fit(grids, classes, parts)
    with pytest.raises(ValueError, match="not seen"):
        m.without(grids[:1], ["nope"], parts[:1])
    with pytest.raises(ValueError, match="not all part"):
        m.without(np.concatenate([grids[:1]] * 3), classes[[0, 0, 0]], parts[[0, 0, 0]])
    with pytest.raises(ValueError, match="zero"):
        m.without(grids, classes, parts)
    with pytest.raises(ValueError, match="counts"):
        GoalModel.from_dict(m.to_dict()).without(grids[:1], classes[:1], parts[:1])


def test_chunked_inference_equals_one_block(monkeypatch):
    import robots.imitation.goal_model as gm

    grids, classes, parts = synthetic(12, seed=9)
    model = GoalModel().fit(grids, classes, parts)
    whole = model.predict_log_proba(grids, missing=[1])
    mpe = model.mpe(grids)
    acc = model.accuracy(grids, classes, parts)
    monkeypatch.setattr(gm, "INFER_ROWS", 7)  # many chunks, the last one partial
    chunked = model.predict_log_proba(grids, missing=[1])
    np.testing.assert_allclose(chunked["class"], whole["class"], rtol=0, atol=1e-12)
    for k in range(4):
        np.testing.assert_allclose(chunked["parts"][k], whole["parts"][k], rtol=0, atol=1e-12)
    assert model.mpe(grids) == mpe
    assert model.accuracy(grids, classes, parts) == acc
    # accuracy agrees with argmaxes of predict_proba done by hand
    proba = model.predict_proba(grids)
    assert acc["class"] == np.mean(model.classes_[proba["class"].argmax(1)] == classes)
    used = parts[:, 2] != ""
    p2 = model.predict_proba(grids, missing=[2])["parts"][2].argmax(1)
    assert acc["missing"][2] == np.mean(model.part_names_[2][p2][used] == parts[used, 2])
