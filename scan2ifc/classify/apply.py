"""Classify a whole cloud: features, prediction on the representatives, labels for every point."""

from __future__ import annotations

import functools
import logging
from importlib import resources
from pathlib import Path

import numpy as np

from .._jit import notice_if_cold
from ..constants import Label
from ..errors import ModelError, check_param
from ..types import Classification, PointCloud
from .model import PointClassifier, config_from_names, feature_mismatch, load_model

log = logging.getLogger(__name__)

DEFAULT_MODEL_NAME = "default_model.npz"


def default_model_path() -> Path:
    """Where the model shipped inside the package lives."""
    return Path(str(resources.files("scan2ifc") / "data" / DEFAULT_MODEL_NAME))


@functools.lru_cache(maxsize=1)
def _cached_default(path: str, mtime: float) -> PointClassifier:
    return load_model(path)


def load_default_model() -> PointClassifier:
    """The classifier shipped with scan2ifc (trained on simulated scenes by
    ``scripts/train_default_model.py``)."""
    path = default_model_path()
    if not path.is_file():
        raise ModelError(f"{path}: the default model is missing from this installation; "
                         "run scripts/train_default_model.py or pass a model")
    return _cached_default(str(path), path.stat().st_mtime)


def model_feature_config(model: PointClassifier) -> dict:
    """The :func:`~scan2ifc.features.compute_features` keyword arguments of a model."""
    cfg = dict(model.feature_config_ or config_from_names(model.feature_names_in_))
    if "radii" in cfg:
        cfg["radii"] = tuple(cfg["radii"])
    if "features" in cfg:
        cfg["features"] = tuple(cfg["features"])
    return cfg


def classify_cloud(
    cloud: PointCloud,
    model: PointClassifier | str | Path | None = None,
    *,
    voxel_size: float | None = None,
    smooth: bool | None = None,
    smooth_radius: float | None = None,
    proba: bool = False,
    exact_votes: bool = False,
    isolated_radius: float = 0.05,
) -> Classification:
    """Label every point of ``cloud`` with a class code.

    Features are computed with the model's own settings on the cloud's representatives (voxel
    centroids), predicted there and spread back to every point: a dense scan costs little more than its grid.

    Parameters
    ----------
    cloud : PointCloud
    model : PointClassifier, a path to a model file, or None for the default model
    voxel_size : float or None, metres
        Override the model's base voxel size (coarser is faster, finer is
        sharper); None keeps the model's setting.
    smooth : bool or None
        Average the class probabilities over ``smooth_radius`` before taking
        the most likely class (removes isolated wrong labels). None: as the
        model was scored, i.e. smoothed when its header holds a
        ``smooth_radius`` (``train_model(smooth_radius=...)``), else not.
    smooth_radius : float or None, metres
        None: the model's ``smooth_radius``, else 0.1.
    proba : bool
        Also return the per-point class probabilities (n, c) float32.
    exact_votes : bool
        Smooth every tree's vote (slower); by default a representative whose
        winner is settled early stops there and its votes so far are smoothed.
    isolated_radius : float, metres
        A noisy scan's points in free space are left unclassified (see :func:`noisy_points`); 0: none.

    Returns
    -------
    Classification
        ``labels`` (n,) uint8 codes, ``proba`` (n, c) or None, ``classes``.

    Raises
    ------
    ModelError
        The model's features cannot be reproduced (names do not match).
    """
    check_param(voxel_size is None or voxel_size > 0, "voxel_size", "classify_cloud", "None or a float in (0, inf)", voxel_size)
    check_param(smooth_radius is None or smooth_radius > 0, "smooth_radius", "classify_cloud", "None or a float in (0, inf)", smooth_radius)
    model = _fitted_model(model)
    if (free := noisy_points(cloud, isolated_radius)) is not None:
        return _spread(classify_cloud(cloud.select(~free), model, voxel_size=voxel_size, smooth=smooth, smooth_radius=smooth_radius,
                                      proba=proba, exact_votes=exact_votes, isolated_radius=0), free)
    own = (getattr(model, "metadata_", None) or {}).get("smooth_radius")
    if smooth is None:
        smooth = own is not None
    if smooth_radius is None:
        smooth_radius = float(own) if own else 0.1
    notice_if_cold()
    vf = _representative_features(cloud, model, voxel_size)
    if smooth or proba:
        lab, p = _label_by_probability(model, vf, smooth=smooth, smooth_radius=smooth_radius, proba=proba,
                                       exact_votes=exact_votes)
    else:  # labels only: the forest's walk may stop once each winner is settled
        p = None
        lab = model.predict(vf.features) if len(vf.points) else np.zeros(0, np.uint8)
    if vf.inverse is not None:
        lab = lab[vf.inverse]
        p = p[vf.inverse] if proba else None
    elif not proba:
        p = None
    log.info("classified %d points (%d representatives)", len(cloud), len(vf.points))
    return Classification(lab.astype(np.uint8), p, tuple(int(c) for c in model.classes_))


def _fitted_model(model: PointClassifier | str | Path | None) -> PointClassifier:
    """The classifier itself: the default one for None, read from a path, checked to be fitted."""
    if model is None:
        model = load_default_model()
    elif isinstance(model, (str, Path)):
        model = load_model(model)
    if not hasattr(model, "ensemble_"):
        raise ModelError("classify_cloud: the classifier is not fitted")
    return model


def _representative_features(cloud: PointCloud, model: PointClassifier, voxel_size: float | None):
    """The model's features on the cloud's representatives, with the names the model was trained on."""
    from ..features import compute_voxel_features

    cfg = model_feature_config(model)
    if voxel_size is not None:
        cfg["voxel_size"] = float(voxel_size)
    try:
        vf = compute_voxel_features(cloud, **cfg)
    except TypeError as exc:  # a setting this version does not know
        raise ModelError(f"classify_cloud: the model's feature settings are not supported ({exc})") from None
    if vf.features.names != model.feature_names_in_:
        raise ModelError(feature_mismatch(model.feature_names_in_, vf.features.names))
    return vf


def _label_by_probability(model: PointClassifier, vf, *, smooth: bool, smooth_radius: float, proba: bool,
                          exact_votes: bool) -> tuple[np.ndarray, np.ndarray]:
    """Labels (and probabilities) of the representatives through the class probabilities, smoothed or not."""
    if proba or exact_votes:
        p = model.predict_proba(vf.features)
    else:
        # the walk stops once a representative's winner is settled, and its votes
        # so far estimate its probabilities; the unsettled ones, whose labels
        # smoothing is there to decide, walk every tree
        _, p = model.predict_votes(vf.features)
    if smooth and not proba:
        # labels only: the winners of the smoothed probabilities, which
        # skips the mean wherever the neighbourhood agrees already
        from .smooth import smooth_winners

        win = smooth_winners(vf.points, p, smooth_radius)
    else:
        if smooth:
            p = _smooth(vf.points, p, smooth_radius)
        win = np.argmax(p, axis=1)
    lab = model.classes_[win] if len(p) else np.zeros(0, np.uint8)
    return lab, p


def noisy_points(cloud: PointCloud, radius: float) -> np.ndarray | None:
    """The isolated points of a noisy scan (:func:`isolated_points`), as a (n,) bool mask;
    None when at most ``NOISY_SHARE`` of its points are isolated.

    A point with no other point within ``radius`` (metres), or within four typical
    point spacings where that is larger, is a return in free space (a mixed pixel,
    a reflection, dust). Where more than ``NOISY_SHARE`` (3 %) of the points are,
    the scan is noisy: :func:`classify_cloud` labels them ``Label.UNCLASSIFIED`` (0),
    with zero probabilities, and leaves them out of the others' features (uniform
    outliers fill the columns the context features read: the floor and ceiling came
    out stair). A scan with fewer is classified whole, as the model was trained: its
    few sparse returns are part of the surfaces the features describe.
    """
    check_param(radius >= 0, "isolated_radius", "classify_cloud", "a float in [0, inf)", radius)
    if radius == 0 or not len(cloud):
        return None
    free = isolated_points(cloud.local_xyz(np.float64), radius)
    if free.mean() <= NOISY_SHARE:
        return None
    log.info("%d isolated points (nothing within %.3f m) left unclassified", int(free.sum()), radius)
    return free


def _spread(kept: Classification, free: np.ndarray) -> Classification:
    """The classification of the points ``~free``, with the ``free`` ones unclassified."""
    labels = np.zeros(len(free), np.uint8)
    labels[~free] = kept.labels
    p = None
    if kept.proba is not None:
        p = np.zeros((len(free), kept.proba.shape[1]), kept.proba.dtype)
        p[~free] = kept.proba
    return Classification(labels, p, kept.classes)


#: the share of isolated points above which a scan is noisy and they are left out (a clean
#: TLS sample has 1 to 2 %: stray returns and the sparse far ends of its surfaces)
NOISY_SHARE = 0.03
#: a point is isolated when nothing lies within this many typical point spacings (or isolated_radius)
ISOLATED_SPACINGS = 4.0


def isolated_points(xyz: np.ndarray, radius: float, *, spacings: float = ISOLATED_SPACINGS,
                    sample: int = 20_000) -> np.ndarray:
    """(n,) bool: the points of ``xyz`` (n, 3) with no other point within ``radius`` (metres),
    or within ``spacings`` times the cloud's typical point spacing where that is larger
    (the median nearest-neighbour distance of ``sample`` points drawn with a fixed seed):
    a sparse scan's points are not outliers for being far apart.

    Two points in one grid cell of edge ``r / sqrt(3)`` are within ``r`` of each
    other, so only the points alone in their cell are looked up in the tree."""
    from scipy.spatial import cKDTree

    xyz = np.asarray(xyz, np.float64)
    out = np.zeros(len(xyz), bool)
    if len(xyz) < 2 or radius <= 0:
        out[:] = len(xyz) == 1
        return out
    tree = cKDTree(xyz)
    pick = np.random.default_rng(0).choice(len(xyz), min(sample, len(xyz)), replace=False)
    spacing = float(np.median(tree.query(xyz[pick], k=2)[0][:, 1]))
    r = max(radius, spacings * spacing)
    ijk = np.floor((xyz - xyz.min(axis=0)) / (r / np.sqrt(3.0))).astype(np.int64)
    span = ijk.max(axis=0) + 1
    keys = (ijk[:, 0] * span[1] + ijk[:, 1]) * span[2] + ijk[:, 2]
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    alone = np.flatnonzero(counts[inverse.ravel()] == 1)
    if len(alone):
        d, _ = tree.query(xyz[alone], k=2, distance_upper_bound=r)
        out[alone] = ~(d[:, 1] <= r)
    return out


def _smooth(points, p, radius):
    from .smooth import smooth_probabilities

    return smooth_probabilities(points, p, radius)


def classify_file(scan, output, *, model=None, proba: bool = False, voxel_size: float | None = None,
                  smooth: bool | None = None, smooth_radius: float | None = None,
                  read_options: dict | None = None) -> Classification:
    """Read ``scan``, classify it and write it to ``output`` with an integer ``label`` field.

    A ``label`` field already in the scan is kept as ``label_input``; with
    ``proba`` every class probability is written as ``proba_<class>`` (float32).
    """
    from ..io import read, write

    cloud = read(scan, **(read_options or {}))
    result = classify_cloud(cloud, model, voxel_size=voxel_size, smooth=smooth, smooth_radius=smooth_radius,
                            proba=proba)
    attrs = {"label": result.labels}
    if "label" in cloud.attributes:
        attrs["label_input"] = cloud.attributes["label"]
    if proba and result.proba is not None:
        for j, c in enumerate(result.classes):
            name = Label(c).name.lower() if c in Label._value2member_map_ else str(c)
            attrs[f"proba_{name}"] = np.ascontiguousarray(result.proba[:, j])
    write(cloud.with_attributes(**attrs), output)
    return result
