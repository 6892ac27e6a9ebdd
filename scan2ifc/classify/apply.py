"""Classify a whole cloud: features, prediction on the representatives, labels for every point."""

from __future__ import annotations

import functools
import logging
from importlib import resources
from pathlib import Path

import numpy as np

from .._jit import notice_if_cold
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
) -> Classification:
    """Label every point of ``cloud`` with a class code.

    Features are computed with the model's own settings on the cloud's
    representatives (voxel centroids), predicted there and spread back to every
    original point, so a dense scan costs little more than its voxel grid.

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
    from ..constants import Label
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
