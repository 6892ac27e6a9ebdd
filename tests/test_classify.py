"""PointClassifier: learning, fast compact prediction, safe files, feature checks, metrics, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from scan2ifc.classify import (
    PointClassifier,
    classify_cloud,
    evaluate,
    format_report,
    load_model,
    parse_label_map,
    train_model,
)
from scan2ifc.classify.model import _digest
from scan2ifc.errors import ModelError, ParameterError
from scan2ifc.types import FeatureTable, PointCloud


def _blobs(n=3000, seed=0):
    """Three well separated clusters in a 4-d feature space with codes 11, 33, 55."""
    rng = np.random.default_rng(seed)
    centres = np.array([[0, 0, 0, 0], [4, 0, 4, 0], [0, 4, 0, 4]], float)
    y = rng.integers(0, 3, n)
    X = centres[y] + rng.normal(scale=0.5, size=(n, 4))
    return FeatureTable(X.astype(np.float32), ("a", "b", "c", "d")), np.array([11, 33, 55])[y].astype(np.uint8)


@pytest.mark.parametrize("estimator", ["random_forest", "decision_tree", "gradient_boosting"])
def test_separable_features_are_learned_and_match_sklearn(estimator):
    ft, y = _blobs()
    clf = PointClassifier(estimator, n_estimators=15, max_depth=8, random_state=0, n_jobs=1)
    assert clf.fit(ft, y) is clf
    assert clf.classes_.tolist() == [11, 33, 55] and clf.n_features_in_ == 4
    test, yt = _blobs(seed=1)
    assert (clf.predict(test) == yt).mean() > 0.99
    p = clf.predict_proba(test)
    assert p.shape == (len(yt), 3) and p.dtype == np.float32
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-5)
    # the compact numba walker gives scikit-learn's own probabilities
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        sk = clf._make().fit(ft.values, y)
    np.testing.assert_allclose(p, sk.predict_proba(test.values), atol=1e-5)


def test_parameters_checked_at_fit():
    ft, y = _blobs(200)
    with pytest.raises(ParameterError, match="'estimator' parameter of PointClassifier"):
        PointClassifier("svm").fit(ft, y)
    with pytest.raises(ParameterError, match="at least 2 classes"):
        PointClassifier().fit(ft, np.full(200, 11))
    with pytest.raises(ModelError, match="not fitted"):
        PointClassifier().predict(ft)


def test_save_load_round_trip_gives_identical_predictions(tmp_path):
    ft, y = _blobs()
    clf = PointClassifier(n_estimators=12, random_state=3).fit(ft, y, feature_config={"radii": [0.1]},
                                                               label_map={1: 11}, metadata={"note": "x"})
    path = clf.save(tmp_path / "m.npz")
    back = load_model(path)
    test, _ = _blobs(seed=2)
    np.testing.assert_array_equal(back.predict_proba(test), clf.predict_proba(test))
    np.testing.assert_array_equal(back.predict(test), clf.predict(test))
    assert back.feature_names_in_ == ft.names and back.classes_.tolist() == [11, 33, 55]
    assert back.feature_config_ == {"radii": [0.1]} and back.label_map_ == {1: 11}
    assert back.metadata_["note"] == "x" and "scikit-learn" in back.metadata_["versions"]
    assert back.get_params() == clf.get_params()


def _rewrite(path, out, **changes):
    """Copy a model file, replacing arrays (keeping the stored checksum unless given)."""
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    data.update(changes)
    np.savez(out, **data)
    return out


def test_tampered_model_is_refused(tmp_path):
    ft, y = _blobs(500)
    path = PointClassifier(n_estimators=3).fit(ft, y).save(tmp_path / "m.npz")
    with np.load(path) as z:
        thr = z["threshold"].copy()
        z["header"].tobytes()
    thr[0] += 1.0
    bad = _rewrite(path, tmp_path / "edited.npz", threshold=thr)
    with pytest.raises(ModelError, match="checksum mismatch"):
        load_model(bad)
    # a flipped byte in the file: zip CRC or checksum catches it
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    (tmp_path / "flipped.npz").write_bytes(bytes(raw))
    with pytest.raises(ModelError):
        load_model(tmp_path / "flipped.npz")
    # an extra entry (e.g. an object array someone slipped in) is refused before anything is read
    np.savez(tmp_path / "extra.npz", **{**dict(np.load(path)), "payload": np.array([1, 2])})
    with pytest.raises(ModelError, match="unexpected or missing"):
        load_model(tmp_path / "extra.npz")
    # a pickle is not a model
    import pickle

    (tmp_path / "evil.npz").write_bytes(pickle.dumps({"x": 1}))
    with pytest.raises(ModelError):
        load_model(tmp_path / "evil.npz")


def test_malformed_trees_and_unknown_types_refused_even_with_a_valid_checksum(tmp_path):
    ft, y = _blobs(500)
    path = PointClassifier(n_estimators=2).fit(ft, y).save(tmp_path / "m.npz")
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    header = data.pop("header").tobytes()
    data.pop("sha256")

    def forge(name, header_bytes, **arrays):
        d = {**data, **arrays}
        digest = _digest(header_bytes, d).encode()
        np.savez(tmp_path / name, **d, header=np.frombuffer(header_bytes, np.uint8), sha256=np.frombuffer(digest, np.uint8))
        return tmp_path / name

    left = data["left"].copy()
    inner = np.flatnonzero(data["feature"] >= 0)[0]
    left[inner] = 0  # a child pointing back at the root: an endless walk
    with pytest.raises(ModelError, match="child does not come after"):
        load_model(forge("loop.npz", header, left=left))
    h = json.loads(header)
    h["estimator"] = "os.system"
    with pytest.raises(ModelError, match="unknown estimator"):
        load_model(forge("type.npz", json.dumps(h).encode()))
    feat = data["feature"].copy()
    feat[inner] = 99
    with pytest.raises(ModelError, match="feature out of range"):
        load_model(forge("feat.npz", header, feature=feat))


def test_feature_name_mismatch_is_a_clear_error():
    ft, y = _blobs(500)
    clf = PointClassifier(n_estimators=3).fit(ft, y)
    other = FeatureTable(ft.values, ("a", "b", "c", "planarity_r100mm"))
    with pytest.raises(ModelError, match=r"missing d; unexpected planarity_r100mm"):
        clf.predict(other)
    swapped = FeatureTable(ft.values, ("b", "a", "c", "d"))
    with pytest.raises(ModelError, match="another order"):
        clf.predict_proba(swapped)


def _scene(seed, n=40000, angle=0.0, shift=(0.0, 0.0, 0.0)):
    """A box room (walls 11, floor 33, ceiling 22) with a round column (66) and a
    handrail on posts (77), randomly sized; rotated about z and shifted."""
    rng = np.random.default_rng(seed)
    w, d, h = rng.uniform(3.5, 5), rng.uniform(3, 4), rng.uniform(2.4, 3.0)
    parts, labels = [], []

    def add(pts, code):
        parts.append(pts)
        labels.append(np.full(len(pts), code, np.uint8))

    k = n // 6
    u, v = rng.random(k), rng.random(k)
    add(np.c_[u * w, v * d, np.zeros(k)], 33)
    add(np.c_[u * w, v * d, np.full(k, h)], 22)
    for side in range(4):
        u, v = rng.random(k // 2), rng.random(k // 2)
        L = w if side < 2 else d
        a = u * L
        c = np.full_like(a, 0.0 if side % 2 == 0 else (d if side < 2 else w))
        add(np.c_[a, c, v * h] if side < 2 else np.c_[c, a, v * h], 11)
    t, zc = rng.random(k // 2) * 2 * math.pi, rng.random(k // 2) * h
    add(np.c_[1.2 + 0.15 * np.cos(t), 1.0 + 0.15 * np.sin(t), zc], 66)
    s = rng.random(k // 4)
    rail = np.c_[0.6 + 2.0 * s, np.full_like(s, d - 0.8), np.full_like(s, 0.9)]
    posts = np.c_[0.6 + 2.0 * rng.integers(0, 3, k // 8) / 2, np.full(k // 8, d - 0.8), rng.random(k // 8) * 0.9]
    add(np.vstack([rail, posts]) + rng.normal(scale=0.004, size=(len(rail) + len(posts), 3)), 77)
    xyz = np.vstack(parts) + rng.normal(scale=0.002, size=(sum(map(len, parts)), 3))
    R = np.array([[math.cos(angle), -math.sin(angle), 0], [math.sin(angle), math.cos(angle), 0], [0, 0, 1]])
    xyz = xyz @ R.T + shift
    return PointCloud(xyz, {"label": np.concatenate(labels)}, offset=np.array(shift), source=f"room{seed}")


def test_classifier_learns_generated_rooms_and_classifies_a_new_one():
    train = [_scene(s) for s in (1, 2)]
    res = train_model(train, split="points", n_estimators=12, max_depth=14, random_state=0,
                      feature_config={"radii": (0.1, 0.3)})
    assert res.metrics["accuracy"] > 0.97
    new = _scene(9, angle=0.9, shift=(2.5e5, 6.1e6, 310.0))  # another room, rotated, at survey coordinates
    out = classify_cloud(new, res.model)
    truth = new.attributes["label"]
    assert out.labels.shape == truth.shape and out.labels.dtype == np.uint8
    m = evaluate(truth, out.labels)
    assert m["accuracy"] > 0.95, format_report(m)
    for cls in ("wall", "floor", "ceiling", "column", "railing"):
        assert m["per_class"][cls]["f1"] > 0.85, (cls, format_report(m))
    # smoothing on request (a model trained without smooth_radius does not smooth); probabilities on request
    sm = classify_cloud(new, res.model, smooth=True, proba=True)
    assert evaluate(truth, sm.labels)["accuracy"] > 0.97
    assert sm.proba.shape == (len(truth), len(sm.classes))
    # a coarser voxel grid still labels every original point
    coarse = classify_cloud(new, res.model, voxel_size=0.05)
    assert coarse.labels.shape == truth.shape and (coarse.labels == truth).mean() > 0.9


def test_split_by_scene_and_mismatching_features_refused():
    scenes = [_scene(s, n=15000) for s in (3, 4, 5)]
    res = train_model(scenes, split="scene", n_estimators=5, max_depth=10, feature_config={"radii": (0.1, 0.3)})
    assert len(res.test_scenes) == 1 and len(res.train_scenes) == 2
    assert res.test_scenes[0] not in res.train_scenes
    clf = res.model
    clf.feature_config_ = {"radii": [0.1, 0.3], "features": ["planarity"]}  # cannot reproduce its own names
    with pytest.raises(ModelError, match="do not match the model"):
        classify_cloud(scenes[0], clf)


def test_metrics_against_a_hand_computed_confusion_matrix():
    t = np.array([11, 11, 11, 55, 55, 77, 77, 33])
    p = np.array([11, 11, 55, 55, 77, 77, 11, 33])
    m = evaluate(t, p, classes=[11, 33, 55, 77])
    assert m["confusion_matrix"] == [[2, 0, 1, 0], [0, 1, 0, 0], [0, 0, 1, 1], [1, 0, 0, 1]]
    assert m["accuracy"] == pytest.approx(5 / 8)
    w = m["per_class"]["wall"]  # tp 2, fp 1, fn 1
    assert (w["precision"], w["recall"], w["iou"]) == (pytest.approx(2 / 3), pytest.approx(2 / 3), pytest.approx(0.5))
    s = m["stair_instance"]  # stair+railing: true {3,4,5,6}, predicted {2,3,4,5}: tp 3, fp 1, fn 1
    assert s["f1"] == pytest.approx(0.75) and s["iou"] == pytest.approx(0.6)
    assert "stair+railing" in format_report(m)


def test_label_map_parsing():
    assert parse_label_map("1:11, 2:55") == {1: 11, 2: 55}
    with pytest.raises(ParameterError):
        parse_label_map("1-11")
    with pytest.raises(ParameterError):
        parse_label_map("1:12")


def test_cli_train_and_classify(tmp_path):
    pytest.importorskip("scan2ifc.io")
    from scan2ifc import io
    from scan2ifc.cli import main

    paths = []
    for s in (6, 7):
        c = _scene(s, n=12000)
        # another labelling scheme: 1 wall, 2 floor, 3 ceiling, 9 others (ignored)
        code = {11: 1, 33: 2, 22: 3}
        lab = np.array([code.get(int(v), 9) for v in c.attributes["label"]], np.int32)
        paths.append(tmp_path / f"room{s}.ply")
        io.write(c.with_attributes(label=np.zeros(len(c), np.uint8), cls=lab), paths[-1])
    model = tmp_path / "model.npz"
    rc = main(["train", *map(str, paths), "-o", str(model), "--label-field", "cls", "--label-map", "1:11,2:33,3:22",
               "--trees", "6", "--max-depth", "10", "-q"])
    assert rc == 0 and model.is_file()
    report = json.loads((tmp_path / "model.metrics.json").read_text())
    assert report["accuracy"] > 0.9 and set(report["classes"]) == {11, 22, 33}
    assert (tmp_path / "model.confusion.png").read_bytes()[:4] == b"\x89PNG"
    out = tmp_path / "labelled.ply"
    assert main(["classify", str(paths[0]), "-o", str(out), "--model", str(model), "--proba", "-q"]) == 0
    back = io.read(out)
    assert back.attributes["label"].shape == (len(back),)
    assert set(np.unique(back.attributes["label"]).tolist()) <= {11, 22, 33}
    assert "proba_wall" in back.attributes
    # a missing label field is a one-line error with exit code 2
    assert main(["train", str(paths[0]), str(paths[1]), "-o", str(tmp_path / "x.npz"), "--label-field", "nope", "-q"]) == 2


def test_default_model_ships_and_finds_the_stairs_of_an_unseen_scene():
    from scan2ifc.classify import default_model_path, load_default_model

    path = default_model_path()
    assert path.is_file() and path.stat().st_size <= 25e6
    model = load_default_model()
    assert not any(n.startswith(("normal_x", "normal_y", "density")) for n in model.feature_names_in_)
    synth = pytest.importorskip("scan2ifc.synth")
    # a seed no training scene used; the simulator's labels are the independent truth
    c = synth.simulate("half_turn", seed=424242, n_points=120_000).cloud
    lab = c.attributes["label"]
    out = classify_cloud(c, model)
    ok = lab > 0
    m = evaluate(lab[ok], out.labels[ok])
    assert m["accuracy"] > 0.9, format_report(m)
    assert m["stair_instance"]["f1"] > 0.85, format_report(m)


def test_weights_and_smoothing_radius_travel_with_the_model(tmp_path):
    from scan2ifc.classify.model import load_model

    scenes = [_scene(s, n=15000) for s in (21, 22)]
    held = [_scene(23, n=15000)]
    kw = {"test_sources": held, "n_estimators": 6, "max_depth": 12, "feature_config": {"radii": (0.1, 0.3)}}
    plain = train_model(scenes, **kw)
    res = train_model(scenes, class_balance=0.5, point_weight=0.5, smooth_radius=0.08, **kw)
    assert res.model.metadata_["smooth_radius"] == 0.08 and res.model.metadata_["class_balance"] == 0.5
    assert "smooth_radius" not in plain.model.metadata_
    # rare classes weigh more: the railing's recall does not drop
    assert res.metrics["per_class"]["railing"]["recall"] >= plain.metrics["per_class"]["railing"]["recall"] - 0.02
    assert res.metrics["accuracy"] > 0.9
    path = tmp_path / "m.npz"
    res.model.save(path)
    model = load_model(path)
    cloud = held[0]
    # the model's own radius is the default; smooth=False still turns it off
    own = classify_cloud(cloud, model)
    explicit = classify_cloud(cloud, model, smooth=True, smooth_radius=0.08)
    off = classify_cloud(cloud, model, smooth=False)
    np.testing.assert_array_equal(own.labels, explicit.labels)
    assert (own.labels != off.labels).any()
    truth = cloud.attributes["label"]
    assert evaluate(truth, own.labels)["accuracy"] == pytest.approx(res.metrics["accuracy"], abs=1e-9)
    with pytest.raises(ParameterError, match="'class_balance'"):
        train_model(scenes, class_balance=2.0, **kw)
    with pytest.raises(ParameterError, match="'smooth_radius'"):
        train_model(scenes, smooth_radius=0.0, **kw)


def test_smoothed_winners_are_the_winners_of_the_neighbourhood_means():
    from scipy.spatial import cKDTree

    from scan2ifc.classify.smooth import smooth_probabilities, smooth_winners

    # a hand case: a lone dissenter in a row of agreeing points is outvoted,
    # a point beyond the radius keeps its own vote
    pts = np.array([[0.01 * i, 0, 0] for i in range(5)] + [[1.0, 0, 0]], np.float32)
    p = np.array([[0.9, 0.1]] * 2 + [[0.4, 0.6]] + [[0.9, 0.1]] * 2 + [[0.3, 0.7]], np.float32)
    assert smooth_winners(pts, p, 0.05).tolist() == [0, 0, 0, 0, 0, 1]
    assert np.allclose(smooth_probabilities(pts, p, 0.05)[2], [0.8, 0.2])

    # regions of agreement (the shortcut) and mixed borders (the mean), against
    # a brute-force mean over a k-d tree's ball
    rng = np.random.default_rng(5)
    pts = rng.uniform(0, 1, (4000, 3)).astype(np.float32)
    region = (pts[:, 0] > 0.5).astype(int) + 2 * (pts[:, 1] > 0.7)
    p = rng.dirichlet(np.ones(4), len(pts)).astype(np.float32) * 0.5
    p[np.arange(len(pts)), region] += 0.5
    flip = rng.random(len(pts)) < 0.05
    p[flip] = p[flip][:, ::-1]
    balls = cKDTree(pts.astype(np.float64)).query_ball_point(pts.astype(np.float64), 0.08)
    mean = np.array([p[b].mean(axis=0) for b in balls])
    brute = np.argmax(mean, axis=1)
    got = smooth_winners(pts, p, 0.08)
    close = np.sort(mean, axis=1)[:, -1] - np.sort(mean, axis=1)[:, -2] < 1e-5  # float32 ties
    assert np.array_equal(got[~close], brute[~close])
    assert np.array_equal(got, np.argmax(smooth_probabilities(pts, p, 0.08), axis=1))
    assert len(smooth_winners(pts[:0], p[:0], 0.08)) == 0
