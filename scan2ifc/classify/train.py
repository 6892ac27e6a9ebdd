"""Training a PointClassifier from labelled clouds, with an honest held-out evaluation.

Each labelled cloud is one *scene*. Features are computed per scene on its
representatives (voxel centroids), each representative gets the majority label
of its points, and the classifier learns from representatives (so densely
scanned surfaces near the scanner do not dominate). Evaluation is per original
point.

Two splits: ``"scene"`` holds out whole scenes (the honest one: nothing of a
test scene is seen in training), ``"points"`` holds out a random 20 % of the
representatives of every scene (the thesis's 80/20 split, optimistic because
neighbouring points are nearly identical).
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..atomic import write_text
from ..constants import Label
from ..errors import ParameterError, ReadError, check_param
from ..types import FeatureTable, PointCloud
from .metrics import evaluate
from .model import PointClassifier

log = logging.getLogger(__name__)

#: the class codes a model learns; other codes (0 = unclassified, or unmapped
#: codes of another scheme) are ignored in training and evaluation
KNOWN_CLASSES = tuple(int(c) for c in Label if c != Label.UNCLASSIFIED)


def parse_label_map(text: str | None) -> dict[int, int]:
    """``"1:11,2:55"`` -> ``{1: 11, 2: 55}`` (source code -> scan2ifc class code)."""
    if not text:
        return {}
    out = {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        try:
            a, b = item.split(":")
            out[int(a)] = int(b)
        except ValueError:
            raise ParameterError(f"The 'label_map' parameter must look like '1:11,2:55'. Got {text!r} instead.") from None
    for v in out.values():
        check_param(v in KNOWN_CLASSES or v == 0, "label_map", "train", f"mapping to class codes {KNOWN_CLASSES} (or 0 to ignore)", text)
    return out


def map_labels(labels: np.ndarray, label_map: dict[int, int] | None) -> np.ndarray:
    """Apply ``label_map`` and set unknown codes to 0 (ignored); returns uint8."""
    lab = np.asarray(labels).astype(np.int64)
    if label_map:
        lut_keys = np.array(list(label_map), np.int64)
        lut_vals = np.array(list(label_map.values()), np.int64)
        out = lab.copy()
        for k, v in zip(lut_keys, lut_vals):
            out[lab == k] = v
        lab = out
    ok = np.isin(lab, KNOWN_CLASSES)
    return np.where(ok, lab, 0).astype(np.uint8)


@dataclass(frozen=True, eq=False)
class LabelledScene:
    """One scene ready for training: features of its representatives and labels.

    rep_labels : (m,) uint8, majority class code of each representative (0: none)
    point_labels : (n,) uint8, mapped class code of every point (0: ignored)
    inverse : (n,) int64 or None, representative of each point
    """

    name: str
    features: object  # FeatureTable of the representatives
    rep_labels: np.ndarray
    point_labels: np.ndarray
    inverse: np.ndarray | None
    config: dict = field(default_factory=dict)
    points: np.ndarray | None = None  # (m, 3) the representatives (for smoothing)


def majority_labels(inverse: np.ndarray | None, labels: np.ndarray, m: int) -> np.ndarray:
    """Most frequent non-zero code among the points of each representative (0 if none)."""
    if inverse is None:
        return labels.copy()
    codes = np.array((0,) + KNOWN_CLASSES, np.int64)
    lut = np.zeros(256, np.int64)
    lut[codes] = np.arange(len(codes))
    idx = lut[labels.astype(np.int64)]
    c = len(codes)
    counts = np.bincount(inverse * c + idx, minlength=m * c).reshape(m, c)
    counts[:, 0] = 0  # ignored points never win
    best = counts.argmax(axis=1)
    best[counts.max(axis=1) == 0] = 0
    return codes[best].astype(np.uint8)


def prepare_scene(source, *, label_field: str = "label", label_map: dict | None = None,
                  feature_config: dict | None = None, name: str | None = None,
                  read_options: dict | None = None) -> LabelledScene:
    """Read (if a path, with ``read_options`` for :func:`scan2ifc.io.read`), map
    labels and compute features of one labelled cloud."""
    from ..features import compute_voxel_features

    if isinstance(source, PointCloud):
        cloud = source
        name = name or cloud.source or "cloud"
    else:
        from ..io import read

        cloud = read(source, **(read_options or {}))
        name = name or str(source)
    if label_field not in cloud.attributes:
        raise ReadError(f"{name}: has no {label_field!r} field (fields: {', '.join(sorted(cloud.attributes)) or 'none'}); "
                        "pass --label-field")
    labels = map_labels(np.asarray(cloud.attributes[label_field]).reshape(-1), label_map)
    vf = compute_voxel_features(cloud, **(feature_config or {}))
    rep = majority_labels(vf.inverse, labels, len(vf.points))
    return LabelledScene(name, vf.features, rep, labels, vf.inverse, vf.config, vf.points)


@dataclass(frozen=True, eq=False)
class TrainResult:
    """A trained model, its held-out metrics and what was trained and tested on."""

    model: PointClassifier
    metrics: dict
    train_scenes: tuple[str, ...]
    test_scenes: tuple[str, ...]
    split: str
    n_train_rows: int
    seconds: float


def _subsample(n: int, k: int | None, rng) -> np.ndarray:
    if k is None or n <= k:
        return np.arange(n)
    return np.sort(rng.choice(n, size=k, replace=False))


def train_model(
    sources, *, label_field: str = "label", label_map: dict | str | None = None, split: str = "scene",
    test_size: float = 0.2, test_sources=None, estimator: str = "random_forest", n_estimators: int = 40,
    max_depth: int | None = 20, min_samples_leaf: int = 3, class_weight: str | None = None, class_balance: float = 0.0,
    point_weight: float = 0.0, max_train_rows: int | None = 600_000, smooth_radius: float | None = None,
    feature_config: dict | None = None, random_state: int = 0, n_jobs: int | None = None, scenes: list | None = None,
    read_options: dict | None = None, unclassified: bool = False,
) -> TrainResult:
    """Train a classifier on labelled clouds and score it on held-out data.

    Parameters
    ----------
    sources : sequence of paths or PointClouds
        Labelled clouds, one scene each.
    label_field : str
        The attribute that holds the class codes.
    label_map : dict or "src:dst,..." string
        Recode another labelling scheme to the class codes (11 Wall, 22
        Ceiling, 33 Floor, 44 Furniture, 55 Stair, 66 Column, 77 Railing);
        codes outside those are ignored.
    split : "scene" or "points"
        Hold out whole scenes (``ceil(test_size * scenes)``, at least one) or a
        random ``test_size`` of every scene's representatives.
    test_sources : sequence or None
        Explicit held-out scenes (then every ``sources`` scene is trained on).
    estimator, n_estimators, max_depth, min_samples_leaf, class_weight, n_jobs
        See :class:`PointClassifier`.
    class_balance : float in [0, 1]
        Weight every training row by its class's share to the power
        ``-class_balance``: 0 leaves the classes as they come, 1 weighs them
        all alike (as ``class_weight="balanced"``), 0.5 is in between (rare
        classes such as railing count more without swamping the walls).
    point_weight : float in [0, 1]
        Weight every representative by its number of original points to this
        power: 0 counts every representative once, 1 counts points (what the
        per-point evaluation scores).
    max_train_rows : int or None
        Random subsample of the training representatives (bounds time and model size).
    smooth_radius : float or None, metres
        Score the held-out data with the class probabilities averaged over this radius
        (:func:`~scan2ifc.classify.smooth.smooth_probabilities`) and store it in the model,
        so that :func:`~scan2ifc.classify.classify_cloud` smooths the same way. None: no smoothing.
    feature_config : dict or None
        Keyword arguments of :func:`~scan2ifc.features.compute_features`.
    random_state : int
        Seed of the split, the subsample and the estimator.
    scenes : list of LabelledScene or None
        Already prepared scenes (skips reading and features; ``sources`` is then ignored).
    read_options : dict or None
        Keyword arguments of :func:`scan2ifc.io.read` for the files.
    unclassified : bool
        Learn code 0 (all points of a representative 0: stray returns, people) as a class, where 0
        means "no surface", not "not labelled" (see :func:`no_surface_report`).

    Returns
    -------
    TrainResult
    """
    t0 = time.perf_counter()
    _check_train_settings(split=split, test_size=test_size, class_balance=class_balance, smooth_radius=smooth_radius,
                          point_weight=point_weight)
    if isinstance(label_map, str):
        label_map = parse_label_map(label_map)
    rng = np.random.default_rng(random_state)
    prepare = dict(label_field=label_field, label_map=label_map, feature_config=feature_config, read_options=read_options)
    scenes, test_scenes = _labelled_scenes(sources, scenes, test_sources, prepare)
    held = _hold_out(scenes, test_scenes, split=split, test_size=test_size, explicit=test_sources is not None,
                     rng=rng, unclassified=unclassified)
    forest = {"n_estimators": n_estimators, "max_depth": max_depth, "min_samples_leaf": min_samples_leaf,
              "class_weight": class_weight, "random_state": random_state, "n_jobs": n_jobs}
    model, n_rows = _fit_classifier(held, _subsampled_rows(held.train_rows, max_train_rows, rng), estimator, forest,
                                    label_map=label_map, split=split, class_balance=class_balance,
                                    point_weight=point_weight, smooth_radius=smooth_radius)
    if unclassified:  # (only then: a model trained as before keeps its header byte for byte)
        model.metadata_["unclassified"] = True
    metrics = _held_out_metrics(model, held.test_parts, smooth_radius)
    metrics.update(split=split, test_scenes=[s.name for s in held.test_scenes])
    model.metadata_["held_out"] = {k: metrics[k] for k in ("accuracy", "stair_instance", "mean_iou") if k in metrics}
    return TrainResult(model, metrics, tuple(s.name for s in held.scenes), tuple(s.name for s in held.test_scenes), split,
                       n_rows, time.perf_counter() - t0)


def _check_train_settings(*, split, test_size, class_balance, smooth_radius, point_weight) -> None:
    check_param(split in ("scene", "points"), "split", "train_model", "'scene' or 'points'", split)
    check_param(0 < test_size < 1, "test_size", "train_model", "a float in (0, 1)", test_size)
    check_param(0 <= class_balance <= 1, "class_balance", "train_model", "a float in [0, 1]", class_balance)
    check_param(smooth_radius is None or smooth_radius > 0, "smooth_radius", "train_model", "None or a float in (0, inf)", smooth_radius)
    check_param(0 <= point_weight <= 1, "point_weight", "train_model", "a float in [0, 1]", point_weight)


def _labelled_scenes(sources, scenes, test_sources, prepare: dict) -> tuple[list[LabelledScene], list[LabelledScene]]:
    """The training scenes and the explicit held-out ones, prepared, all with the same features."""
    if scenes is None:
        from ..progress import progress

        scenes = [prepare_scene(s, **prepare) for s in progress(list(sources), "features")]
    test_scenes = []
    if test_sources is not None:
        test_scenes = [s if isinstance(s, LabelledScene) else prepare_scene(s, **prepare) for s in test_sources]
    if not scenes:
        raise ParameterError("train_model needs at least one labelled scene")
    names = scenes[0].features.names
    for s in scenes + test_scenes:
        if s.features.names != names:
            raise ParameterError(f"{s.name}: its features differ from the other scenes' (use one feature_config)")
    return scenes, test_scenes


@dataclass(frozen=True, eq=False)
class _HeldOut:
    """The split of the labelled scenes into training and held-out data.

    scenes, test_scenes : the scenes trained on and those held out whole
    train_rows : (scene, representative rows) trained on, per training scene
    test_parts : (scene, representative rows) scored, per scene; rows None: the whole scene
    """

    scenes: list
    test_scenes: list
    train_rows: list
    test_parts: list


def _hold_out(scenes, test_scenes, *, split: str, test_size: float, explicit: bool, rng,
              unclassified: bool = False) -> _HeldOut:
    """Hold out whole scenes, or a random share of every scene's representatives (``explicit``: the given test scenes;
    ``unclassified``: representatives of code 0 are rows too)."""
    train_rows, test_parts = [], []
    if split == "scene" and not explicit:
        if len(scenes) < 2:
            raise ParameterError("split='scene' needs at least 2 labelled scenes (or use split='points')")
        k = max(1, int(math.ceil(test_size * len(scenes))))
        held = set(rng.permutation(len(scenes))[:k].tolist())
        test_scenes = [s for i, s in enumerate(scenes) if i in held]
        scenes = [s for i, s in enumerate(scenes) if i not in held]
    for s in scenes:
        valid = np.arange(len(s.rep_labels)) if unclassified else np.flatnonzero(s.rep_labels > 0)
        if split == "points" and not explicit:
            perm = rng.permutation(valid)
            nt = int(round(test_size * len(valid)))
            test_rows, valid = np.sort(perm[:nt]), np.sort(perm[nt:])
            test_parts.append((s, test_rows))
        train_rows.append((s, valid))
    for s in test_scenes:
        test_parts.append((s, None))
    return _HeldOut(scenes, test_scenes, train_rows, test_parts)


def _subsampled_rows(train_rows, max_train_rows: int | None, rng) -> list:
    """Every scene's training rows, cut to a random ``max_train_rows`` of them all."""
    # the subsample is drawn over all training rows at once, then each scene
    # gives only its chosen rows: the full feature matrix is never copied
    sizes = np.array([len(r) for _, r in train_rows])
    keep = _subsample(int(sizes.sum()), max_train_rows, rng)
    bounds = np.concatenate([[0], np.cumsum(sizes)])
    return [(s, r[keep[(keep >= a) & (keep < b)] - a]) for (s, r), a, b in zip(train_rows, bounds[:-1], bounds[1:])]


def _fit_classifier(held: _HeldOut, train_rows, estimator: str, forest: dict, *, label_map, split: str,
                    class_balance: float, point_weight: float, smooth_radius: float | None) -> tuple[PointClassifier, int]:
    """The classifier fitted on the training rows, with what it was trained on in its metadata; and the rows' number."""

    X = np.concatenate([s.features.values[r] for s, r in train_rows])
    y = np.concatenate([s.rep_labels[r] for s, r in train_rows])
    if len(np.unique(y)) < 2:
        raise ParameterError("the training scenes hold fewer than 2 labelled classes")
    w = _row_weights(train_rows, y, point_weight=point_weight, class_balance=class_balance)
    model = PointClassifier(estimator, **forest)
    log.info("training %s on %d rows of %d features", estimator, len(y), X.shape[1])
    model.fit(FeatureTable(X, held.scenes[0].features.names), y, sample_weight=w, feature_config=held.scenes[0].config,
              label_map=label_map or {},
              metadata={"train_scenes": [s.name for s in held.scenes], "test_scenes": [s.name for s, _ in held.test_parts],
                        "split": split, "n_train_rows": int(len(y)), "class_balance": float(class_balance),
                        "point_weight": float(point_weight)})
    del X
    if smooth_radius is not None:
        model.metadata_["smooth_radius"] = float(smooth_radius)
    return model, int(len(y))


def _row_weights(train_rows, y: np.ndarray, *, point_weight: float, class_balance: float) -> np.ndarray | None:
    """Sample weights of the training rows (mean 1), or None when every row counts alike."""
    w = None
    if point_weight > 0:
        w = np.concatenate([(np.bincount(s.inverse, minlength=len(s.rep_labels))[r] if s.inverse is not None
                             else np.ones(len(r))).astype(np.float64) ** point_weight for s, r in train_rows])
    if class_balance > 0:
        _, inv, cnt = np.unique(y, return_inverse=True, return_counts=True)
        cw = (cnt / cnt.sum()) ** -class_balance
        w = cw[inv] if w is None else w * cw[inv]
    if w is not None:
        w = w * (len(w) / w.sum())  # mean 1: only the ratios between rows matter
    return w


def _held_out_metrics(model: PointClassifier, test_parts, smooth_radius: float | None) -> dict:
    """Held-out evaluation, per original point (of the scored rows' representatives)."""
    yt, yp = [], []
    for s, rows in test_parts:
        t, p = _held_out_labels(model, s, rows, smooth_radius)
        ok = t > 0
        yt.append(t[ok])
        yp.append(p[ok])
    return evaluate(np.concatenate(yt), np.concatenate(yp), model.classes_) if yt else {}


def scene_predictions(model: PointClassifier, scene: LabelledScene, smooth_radius: float | None = None):
    """(truth, prediction) of every original point of a prepared scene, (n,) uint8 each, with the
    class probabilities averaged over ``smooth_radius`` as :func:`~scan2ifc.classify.classify_cloud` does."""
    return _held_out_labels(model, scene, None, smooth_radius)


def no_surface_report(truth: np.ndarray, pred: np.ndarray) -> dict:
    """What the points of truth 0 (no surface: stray returns, mixed pixels, people) were called:
    their number, and how many were called stair or railing, or 0."""
    from ..constants import STAIR_LABELS

    z = np.asarray(truth) == 0
    p = np.asarray(pred)[z]
    return {"n_points": int(z.sum()), "stair_or_railing": int(np.isin(p, [int(c) for c in STAIR_LABELS]).sum()),
            "unclassified": int((p == 0).sum())}


def _held_out_labels(model: PointClassifier, s: LabelledScene, rows, smooth_radius: float | None):
    """(truth, prediction) of the original points of a held-out scene or of its held-out rows."""
    if smooth_radius is not None and s.points is not None:
        from .smooth import smooth_probabilities

        # (the votes classify_cloud smooths, so these metrics are what it gives)
        p = smooth_probabilities(s.points, model.predict_votes(s.features)[1], smooth_radius)
        pred_rep = model.classes_[np.argmax(p, axis=1)]
    else:
        pred_rep = model.predict(s.features)
    if s.inverse is None:
        pts = np.arange(len(s.point_labels)) if rows is None else rows
        return s.point_labels[pts], pred_rep[pts]
    if rows is None:
        return s.point_labels, pred_rep[s.inverse]
    sel = np.zeros(len(s.rep_labels), bool)
    sel[rows] = True
    m = sel[s.inverse]
    return s.point_labels[m], pred_rep[s.inverse[m]]


def train_to_files(sources, output, *, report=None, png=None, **kwargs) -> TrainResult:
    """:func:`train_model`, then write the model to ``output`` and the metrics as
    JSON (``report``, default ``<output stem>.metrics.json``) and a confusion
    matrix PNG (``png``, default ``<output stem>.confusion.png``; ``False`` skips it).

    Returns the :class:`TrainResult`; the paths written are in ``result.metrics["files"]``.
    """

    from .metrics import save_confusion_png

    output = Path(output)
    if not output.parent.is_dir():
        from ..errors import WriteError

        raise WriteError(f"{output}: cannot write, the folder {output.parent} does not exist")
    result = train_model(sources, **kwargs)
    stem = output.name[:-4] if output.name.endswith(".npz") else output.name
    report = Path(report) if report else output.with_name(stem + ".metrics.json")
    result.model.save(output)
    files = {"model": str(output), "report": str(report)}
    if png is not False:
        png = Path(png) if png else output.with_name(stem + ".confusion.png")
        save_confusion_png(result.metrics, png)
        files["png"] = str(png)
    result.metrics["files"] = files
    result.metrics["train_scenes"] = list(result.train_scenes)
    result.metrics["seconds"] = round(result.seconds, 2)
    write_text(report, json.dumps(result.metrics, indent=1))
    return result
