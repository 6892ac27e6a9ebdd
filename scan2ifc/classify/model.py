"""PointClassifier: a scikit-learn style classifier of per-point features, with safe files.

The estimator (a random forest by default; a single decision tree or
histogram gradient boosting as the thesis's section 5.1 alternatives) is
trained by scikit-learn and then kept only as a compact tree ensemble
(:mod:`scan2ifc.classify.forest`): predicting needs neither scikit-learn's
objects nor pickle, and the file is plain arrays.

File format
-----------
An uncompressed-or-deflated ``.npz`` (zip of ``.npy``) read with
``allow_pickle=False`` (so no object can be built, no code can run) holding
exactly the arrays of the ensemble, ``classes``, ``feature_importances``, a
JSON ``header`` (format name and version, estimator, feature names, feature
settings, label map, library versions, training notes) and ``sha256``, a
SHA-256 over the header and every array (name, dtype, shape, bytes). A file
whose checksum does not match, with unknown or missing arrays, of another
format version or whose trees are malformed is refused with
:class:`~scan2ifc.errors.ModelError`. The checksum detects corruption and
edits; it is not a signature (anyone can write a new valid file), but a valid
file can only ever change predictions, never run anything.
"""

from __future__ import annotations

import hashlib
import json
import logging
import re
import zipfile
from pathlib import Path

import numpy as np

from .._version import __version__
from ..atomic import atomic_path
from ..constants import Label
from ..errors import ModelError, ParameterError, ReadError, check_param
from ..types import FeatureTable
from . import forest

log = logging.getLogger(__name__)

FORMAT = "scan2ifc-point-classifier"
FORMAT_VERSION = 1
ESTIMATORS = ("random_forest", "decision_tree", "gradient_boosting")
_ARRAYS = ("feature", "threshold", "left", "right", "roots", "leaf_values", "baseline", "classes", "feature_importances")
_DTYPES = {
    "feature": "<i4", "threshold": "<f4", "left": "<i4", "right": "<i4", "roots": "<i4",
    "leaf_values": "<f4", "baseline": "<f4", "classes": "|u1", "feature_importances": "<f4",
}


def _versions() -> dict:
    import numba
    import scipy
    import sklearn

    return {"scan2ifc": __version__, "numpy": np.__version__, "scikit-learn": sklearn.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__}


def _digest(header: bytes, arrays: dict) -> str:
    h = hashlib.sha256()
    h.update(b"header\0")
    h.update(header)
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"\0{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


class PointClassifier:
    """Classify points from their features (scikit-learn conventions).

    Parameters
    ----------
    estimator : "random_forest", "decision_tree" or "gradient_boosting"
        RandomForestClassifier, DecisionTreeClassifier or
        HistGradientBoostingClassifier of scikit-learn.
    n_estimators : int
        Trees of the forest, or boosting iterations.
    max_depth : int or None
        Depth limit of every tree (None: unlimited; for boosting, None means
        ``max_leaf_nodes=31`` trees).
    min_samples_leaf : int
        Smallest leaf; larger values give smaller, smoother models.
    max_samples : float or None
        Fraction of the rows each forest tree is grown on (bootstrap).
    class_weight : "balanced" or None
        Reweight classes inversely to their frequency (helps rare classes
        such as railings).
    learning_rate : float
        Boosting only.
    random_state : int
        Seed of every random choice.
    n_jobs : int or None
        Threads used to fit (a forest's trees; boosting's OpenMP loops).

    Attributes (after :meth:`fit`)
    ------------------------------
    classes_ : (c,) uint8 label codes
    feature_names_in_ : tuple of str
    n_features_in_ : int
    ensemble_ : TreeEnsemble
    feature_importances_ : (k,) float32
    feature_config_ : dict or None, the :func:`~scan2ifc.features.compute_features`
        settings the features were computed with
    label_map_ : dict, source code -> class code applied to the training labels
    metadata_ : dict, library versions and training notes
    """

    def __init__(self, estimator: str = "random_forest", *, n_estimators: int = 40, max_depth: int | None = 20,
                 min_samples_leaf: int = 3, max_samples: float | None = None, class_weight: str | None = None,
                 learning_rate: float = 0.1, random_state: int = 0, n_jobs: int | None = None):
        self.estimator = estimator
        self.n_estimators = n_estimators
        self.max_depth = max_depth
        self.min_samples_leaf = min_samples_leaf
        self.max_samples = max_samples
        self.class_weight = class_weight
        self.learning_rate = learning_rate
        self.random_state = random_state
        self.n_jobs = n_jobs

    # -- scikit-learn protocol ---------------------------------------------------------------
    def get_params(self, deep: bool = True) -> dict:
        return {k: getattr(self, k) for k in ("estimator", "n_estimators", "max_depth", "min_samples_leaf",
                                                "max_samples", "class_weight", "learning_rate", "random_state", "n_jobs")}

    def set_params(self, **params) -> PointClassifier:
        for k, v in params.items():
            if k not in self.get_params():
                raise ParameterError(f"PointClassifier has no parameter {k!r}")
            setattr(self, k, v)
        return self

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"PointClassifier({args})"

    def _make(self):
        f = "PointClassifier"
        check_param(self.estimator in ESTIMATORS, "estimator", f, f"one of {ESTIMATORS}", self.estimator)
        check_param(isinstance(self.n_estimators, int) and self.n_estimators >= 1, "n_estimators", f, "an int in [1, inf)", self.n_estimators)
        check_param(self.max_depth is None or (isinstance(self.max_depth, int) and self.max_depth >= 1), "max_depth", f,
                    "None or an int in [1, inf)", self.max_depth)
        check_param(isinstance(self.min_samples_leaf, int) and self.min_samples_leaf >= 1, "min_samples_leaf", f, "an int in [1, inf)", self.min_samples_leaf)
        check_param(self.class_weight in (None, "balanced"), "class_weight", f, "None or 'balanced'", self.class_weight)
        check_param(self.max_samples is None or (isinstance(self.max_samples, float) and 0 < self.max_samples <= 1),
                    "max_samples", f, "None or a float in (0, 1]", self.max_samples)
        if self.estimator == "random_forest":
            from sklearn.ensemble import RandomForestClassifier

            return RandomForestClassifier(n_estimators=self.n_estimators, max_depth=self.max_depth,
                                          min_samples_leaf=self.min_samples_leaf, max_samples=self.max_samples,
                                          class_weight=self.class_weight, random_state=self.random_state,
                                          n_jobs=self.n_jobs)
        if self.estimator == "decision_tree":
            from sklearn.tree import DecisionTreeClassifier

            return DecisionTreeClassifier(max_depth=self.max_depth, min_samples_leaf=self.min_samples_leaf,
                                          class_weight=self.class_weight, random_state=self.random_state)
        from sklearn.ensemble import HistGradientBoostingClassifier

        return HistGradientBoostingClassifier(max_iter=self.n_estimators, max_depth=self.max_depth,
                                              min_samples_leaf=self.min_samples_leaf, learning_rate=self.learning_rate,
                                              class_weight=self.class_weight, early_stopping=False,
                                              random_state=self.random_state)

    def fit(self, features: FeatureTable, labels, *, sample_weight=None, feature_config: dict | None = None,
            label_map: dict | None = None, metadata: dict | None = None) -> PointClassifier:
        """Learn labels from features.

        Parameters
        ----------
        features : FeatureTable (n rows)
        labels : (n,) integer class codes (0..255)
        sample_weight : (n,) float or None
        feature_config : the feature settings, stored in the model so that
            :func:`~scan2ifc.classify.classify_cloud` recomputes the same features
        label_map, metadata : stored as they are (JSON-serialisable)

        Returns
        -------
        self
        """
        if not isinstance(features, FeatureTable):
            raise ParameterError(f"The 'features' parameter of PointClassifier.fit must be a FeatureTable. Got {type(features).__name__} instead.")
        y = np.asarray(labels)
        if y.shape != (len(features.values),):
            raise ParameterError(f"The 'labels' parameter of PointClassifier.fit must have {len(features.values)} entries. Got shape {y.shape} instead.")
        if len(y) == 0 or y.min() < 0 or y.max() > 255:
            raise ParameterError("The 'labels' parameter of PointClassifier.fit must be class codes in [0, 255] (and not empty).")
        classes = np.unique(y)
        if len(classes) < 2:
            raise ParameterError(f"The 'labels' parameter of PointClassifier.fit must hold at least 2 classes. Got only {classes.tolist()}.")
        X = np.ascontiguousarray(features.values, dtype=np.float32)
        if not np.isfinite(X).all():
            raise ParameterError("The 'features' parameter of PointClassifier.fit must be finite.")
        est = self._make()
        if self.estimator == "gradient_boosting" and self.n_jobs:
            # histogram boosting threads through OpenMP; n_jobs caps it there too
            from threadpoolctl import threadpool_limits

            with threadpool_limits(limits=int(self.n_jobs)):
                est.fit(X, y.astype(np.uint8), sample_weight=sample_weight)
        else:
            est.fit(X, y.astype(np.uint8), sample_weight=sample_weight)
        self.ensemble_ = forest.from_sklearn(est)
        self.classes_ = est.classes_.astype(np.uint8)
        self.feature_names_in_ = tuple(features.names)
        self.n_features_in_ = len(features.names)
        imp = getattr(est, "feature_importances_", None)
        self.feature_importances_ = (np.asarray(imp, np.float32) if imp is not None
                                     else np.zeros(self.n_features_in_, np.float32))
        self.feature_config_ = _jsonable(feature_config) if feature_config is not None else None
        self.label_map_ = {int(k): int(v) for k, v in (label_map or {}).items()}
        self.metadata_ = dict(_jsonable(metadata or {}), versions=_versions())
        return self

    # -- prediction -------------------------------------------------------------------------------
    def _check(self, features: FeatureTable, where: str) -> np.ndarray:
        if not hasattr(self, "ensemble_"):
            raise ModelError(f"PointClassifier.{where}: the classifier is not fitted; call fit() or load_model() first")
        names = tuple(features.names)
        if names != self.feature_names_in_:
            raise ModelError(feature_mismatch(self.feature_names_in_, names))
        X = np.ascontiguousarray(features.values, dtype=np.float32)
        if not np.isfinite(X).all():
            raise ParameterError(f"The 'features' parameter of PointClassifier.{where} must be finite.")
        return X

    def predict_proba(self, features: FeatureTable) -> np.ndarray:
        """Class probabilities, (n, c) float32, columns in the order of ``classes_``."""
        X = self._check(features, "predict_proba")
        return forest.predict_proba(self.ensemble_, X)

    def predict_votes(self, features: FeatureTable) -> tuple[np.ndarray, np.ndarray]:
        """Class codes (n,) uint8 and class shares (n, c) float32 of the trees each row walked.

        The walk of a row stops once its winner is settled (see
        :func:`~scan2ifc.classify.forest.predict_classes`), so the shares equal
        :meth:`predict_proba` where the winner is unclear and estimate it elsewhere.
        """
        X = self._check(features, "predict_votes")
        idx, share = forest.predict_classes(self.ensemble_, X, votes=True)
        return self.classes_[idx], share

    def predict(self, features: FeatureTable) -> np.ndarray:
        """Class codes, (n,) uint8."""
        X = self._check(features, "predict")
        return self.classes_[forest.predict_classes(self.ensemble_, X)]

    # -- persistence ---------------------------------------------------------------------------
    def header(self) -> dict:
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "estimator": self.estimator,
            "params": self.get_params(),
            "kind": self.ensemble_.kind,
            "n_features": self.n_features_in_,
            "feature_names": list(self.feature_names_in_),
            "feature_config": self.feature_config_,
            "classes": [int(c) for c in self.classes_],
            "class_names": [Label(int(c)).name.lower() if int(c) in Label._value2member_map_ else str(int(c))
                            for c in self.classes_],
            "label_map": {str(k): v for k, v in self.label_map_.items()},
            "metadata": self.metadata_,
        }

    def save(self, path) -> Path:
        """Write the model to ``path`` (an ``.npz``) atomically; return the path."""
        if not hasattr(self, "ensemble_"):
            raise ModelError(f"{path}: cannot save an unfitted PointClassifier")
        path = Path(path)
        arrays = dict(self.ensemble_.arrays())
        arrays["classes"] = self.classes_.astype(np.uint8)
        arrays["feature_importances"] = self.feature_importances_.astype(np.float32)
        header = json.dumps(self.header(), sort_keys=True).encode("utf-8")
        digest = _digest(header, arrays)
        payload = dict(arrays, header=np.frombuffer(header, np.uint8), sha256=np.frombuffer(digest.encode(), np.uint8))
        with atomic_path(path, suffix=".npz") as tmp:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, **payload)
        return path


def _jsonable(obj):
    """Plain JSON data (tuples become lists, numpy scalars Python numbers)."""
    return json.loads(json.dumps(obj, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))


def feature_mismatch(expected, got) -> str:
    """The one-line message of a feature-name mismatch."""
    expected, got = tuple(expected), tuple(got)
    missing = [n for n in expected if n not in got]
    extra = [n for n in got if n not in expected]
    if not missing and not extra:
        detail = "the same names in another order"
    else:
        parts = []
        if missing:
            parts.append(f"missing {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}")
        if extra:
            parts.append(f"unexpected {', '.join(extra[:5])}{' ...' if len(extra) > 5 else ''}")
        detail = "; ".join(parts)
    return (f"the features do not match the model: it was trained on {len(expected)} features, got {len(got)} "
            f"({detail}); compute them with the model's feature settings (model.feature_config_)")


def load_model(path) -> PointClassifier:
    """Read a model written by :meth:`PointClassifier.save`, refusing anything else.

    Never unpickles or executes anything: the file is read as plain numeric
    arrays, its checksum verified and its trees validated.

    Raises
    ------
    ReadError
        The file is missing.
    ModelError
        The file is not a scan2ifc model, has been modified, or is malformed.
    """

    path = Path(path)
    if not path.is_file():
        raise ReadError(f"{path}: no such model file")
    try:
        with np.load(path, allow_pickle=False) as z:
            names = set(z.files)
            expected = set(_ARRAYS) | {"header", "sha256"}
            if names != expected:
                odd = sorted(names ^ expected)
                raise ModelError(f"{path}: not a scan2ifc model file (unexpected or missing entries: {', '.join(odd[:6])})")
            data = {k: z[k] for k in names}
    except ModelError:
        raise
    except (ValueError, OSError, zipfile.BadZipFile, EOFError, KeyError) as exc:
        raise ModelError(f"{path}: not a readable scan2ifc model file ({exc})") from None
    header_bytes = data.pop("header")
    digest = data.pop("sha256")
    if header_bytes.dtype != np.uint8 or digest.dtype != np.uint8:
        raise ModelError(f"{path}: not a scan2ifc model file (bad header)")
    for name, dt in _DTYPES.items():
        if data[name].dtype.str != dt:
            raise ModelError(f"{path}: entry {name!r} has dtype {data[name].dtype}, expected {np.dtype(dt)}")
    header_raw = header_bytes.tobytes()
    if _digest(header_raw, data) != digest.tobytes().decode("ascii", "replace"):
        raise ModelError(f"{path}: the model file was modified or damaged after it was saved (checksum mismatch); "
                         "re-train it or fetch a fresh copy")
    try:
        header = json.loads(header_raw.decode("utf-8"))
    except ValueError:
        raise ModelError(f"{path}: the model header is not valid JSON") from None
    if header.get("format") != FORMAT:
        raise ModelError(f"{path}: not a scan2ifc model file (format {header.get('format')!r})")
    if header.get("format_version") != FORMAT_VERSION:
        raise ModelError(f"{path}: model format version {header.get('format_version')!r} is not supported "
                         f"(this scan2ifc reads version {FORMAT_VERSION})")
    if header.get("estimator") not in ESTIMATORS or header.get("kind") not in forest.KINDS:
        raise ModelError(f"{path}: unknown estimator type {header.get('estimator')!r}/{header.get('kind')!r}")
    names = tuple(header.get("feature_names", ()))
    if len(names) != header.get("n_features") or len(data["feature_importances"]) != len(names):
        raise ModelError(f"{path}: the feature names do not match the model's feature count")
    ens = forest.TreeEnsemble(kind=header["kind"], n_features=len(names),
                              **{k: data[k] for k in ("feature", "threshold", "left", "right", "roots", "leaf_values", "baseline")})
    ens.validate(str(path))
    classes = data["classes"]
    if len(classes) != ens.n_classes or list(map(int, classes)) != header.get("classes"):
        raise ModelError(f"{path}: the class list does not match the trees")
    params = {k: v for k, v in header.get("params", {}).items() if k in PointClassifier().get_params()}
    clf = PointClassifier(**{**params, "estimator": header["estimator"]})
    clf.ensemble_ = ens
    clf.classes_ = classes.astype(np.uint8)
    clf.feature_names_in_ = names
    clf.n_features_in_ = len(names)
    clf.feature_importances_ = data["feature_importances"]
    clf.feature_config_ = header.get("feature_config")
    clf.label_map_ = {int(k): int(v) for k, v in header.get("label_map", {}).items()}
    clf.metadata_ = header.get("metadata", {})
    return clf


_SUFFIX = re.compile(r"^(?P<base>.+)_r(?P<mm>\d+)mm$")


def config_from_names(names) -> dict:
    """Feature settings implied by feature names alone (radii and selection; defaults otherwise)."""
    radii, feats = [], []
    for n in names:
        m = _SUFFIX.match(n)
        base = m.group("base") if m else n
        if m:
            r = int(m.group("mm")) / 1000.0
            if r not in radii:
                radii.append(r)
        if base not in feats:
            feats.append(base)
    return {"radii": tuple(radii), "features": tuple(feats)}
