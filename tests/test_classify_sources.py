"""Training on several sources: points of no surface learned as class 0, and the wider scene variety."""

from __future__ import annotations

import numpy as np
from test_classify import _scene

from scan2ifc.classify import train_model
from scan2ifc.classify.train import no_surface_report, prepare_scene, scene_predictions
from scan2ifc.constants import Label
from scan2ifc.synth import build_scene
from scan2ifc.synth._mesh import MeshBuilder
from scan2ifc.synth.props import GUARD_STYLES, guard_railing
from scan2ifc.types import PointCloud

FC = {"radii": (0.1, 0.3)}


def _with_strays(seed: int, n: int = 20000, strays: int = 1500) -> PointCloud:
    """A generated room plus stray returns (code 0) floating in its air, 0.3 m or more from every surface."""
    room = _scene(seed, n=n)
    rng = np.random.default_rng([seed, 7])
    lo, hi = room.xyz.min(0) + 0.3, room.xyz.max(0) - 0.3
    p = lo + rng.random((strays, 3)) * (hi - lo)
    far = np.min(np.linalg.norm(p[:, None, :] - room.xyz[None, ::40, :], axis=2), axis=1) > 0.3
    p = p[far]
    lab = np.concatenate([room.attributes["label"], np.zeros(len(p), np.uint8)])
    return PointCloud(np.vstack([room.xyz, p]), {"label": lab}, source=f"strays{seed}")


def test_no_surface_points_learned_as_class_0_and_never_scored_as_a_class():
    train = [prepare_scene(_with_strays(s), feature_config=FC) for s in (1, 2)]
    test = prepare_scene(_with_strays(9), feature_config=FC)
    kw = dict(scenes=train, test_sources=[test], n_estimators=8, max_depth=12, random_state=0, n_jobs=1)
    plain = train_model(None, **kw)
    learned = train_model(None, unclassified=True, **kw)
    assert 0 not in plain.model.classes_.tolist() and 0 in learned.model.classes_.tolist()
    assert learned.model.metadata_["unclassified"] is True
    t, p0 = scene_predictions(plain.model, test)
    _, p1 = scene_predictions(learned.model, test)
    stray = t == 0
    assert stray.sum() > 500
    # the plain model has no answer 0; the one that learned it calls most strays 0
    assert not np.any(p0 == 0)
    assert (p1[stray] == 0).mean() > 0.6
    # surfaces stay surfaces (held-out figures leave truth 0 out either way)
    assert learned.metrics["accuracy"] > 0.9 and learned.metrics["n_points"] == int((~stray).sum())
    z = no_surface_report(t, p1)
    assert z == {"n_points": int(stray.sum()),
                 "stair_or_railing": int(np.isin(p1[stray], [Label.STAIR, Label.RAILING]).sum()),
                 "unclassified": int((p1[stray] == 0).sum())}


def test_props_add_columns_wall_features_furniture_and_railings_only_when_asked():
    plain, again = build_scene("half_turn", seed=31), build_scene("half_turn", seed=31, props=False)
    np.testing.assert_array_equal(plain.vertices, again.vertices)
    more = {Label.WALL: 0, Label.FURNITURE: 0, Label.COLUMN: 0}
    for seed in range(31, 37):
        a, b = build_scene("half_turn", seed=seed), build_scene("half_turn", seed=seed, props=True)
        for code in more:
            more[code] += int((b.triangle_label == code).sum() - (a.triangle_label == code).sum())
        assert set(np.unique(b.triangle_label).tolist()) <= {int(c) for c in Label if c != Label.UNCLASSIFIED}
        # the staircase itself is the same
        assert (a.triangle_label == Label.STAIR).sum() == (b.triangle_label == Label.STAIR).sum()
    assert all(v > 0 for v in more.values()), more


def test_guard_railing_styles_stand_on_their_run_at_their_height():
    for style in GUARD_STYLES[1:]:
        mb = MeshBuilder()
        guard_railing(mb, (0.0, 0.0, 3.0), (2.0, 0.0, 3.0), 1.0, style, 4, (60, 60, 60))
        v, t, lab, ins, _ = mb.arrays()
        assert len(t) and np.all(lab == Label.RAILING) and np.all(ins == 4)
        assert v[:, 2].min() >= 3.0 - 1e-9 and v[:, 2].max() <= 4.0 + 0.03
        assert np.abs(v[:, 1]).max() < 0.05 and -0.03 <= v[:, 0].min() and v[:, 0].max() <= 2.03


def test_slab_faces_are_floor_seen_from_above_and_ceiling_seen_from_below():
    from scan2ifc.synth import scan_mesh
    from scan2ifc.synth.truth import floor_or_ceiling_by_view

    mb = MeshBuilder()
    mb.box((-3.0, -3.0, -0.1), (3.0, 3.0, 0.1), Label.FLOOR)  # one slab, Floor on every face (as an IFC slab)
    mb.box((-3.0, 3.0, -2.0), (3.0, 3.2, 2.0), Label.WALL)
    v, t, lab, ins, _ = mb.arrays()
    st = np.array([[0.0, 0.0, 1.5], [0.5, 0.5, -1.5]])
    cloud = scan_mesh(v, t, lab, ins, st, mode="tls", n_points=20000, noise=0.001, seed=3)
    a = cloud.attributes
    out = floor_or_ceiling_by_view(a["label"], cloud.xyz, st, a["scan_index"], a["triangle"], v, t)
    z = cloud.xyz[:, 2]
    slab = (a["triangle"] >= 0) & (a["label"] == Label.FLOOR)
    top, bottom = slab & (np.abs(z - 0.1) < 0.01), slab & (np.abs(z + 0.1) < 0.01)
    assert top.sum() > 1000 and bottom.sum() > 1000
    assert np.all(out[top] == Label.FLOOR) and np.all(out[bottom] == Label.CEILING)
    assert np.array_equal(out[a["label"] == Label.WALL], a["label"][a["label"] == Label.WALL])
