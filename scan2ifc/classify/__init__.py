"""Point classification (thesis section 3.2.2): a PointClassifier over geometric features.

::

    from scan2ifc.classify import PointClassifier, load_model, classify_cloud
    clf = PointClassifier("random_forest", n_estimators=40).fit(features, labels)
    clf.save("model.npz"); clf = load_model("model.npz")
    result = classify_cloud(cloud)            # the default model shipped with scan2ifc

Models are stored as plain arrays with a checksum (no pickle, nothing
executes on load) and predict with a compiled tree walker; see
:mod:`scan2ifc.classify.model` for the file format and
:mod:`scan2ifc.classify.forest` for the tree layout.
"""

from .apply import classify_cloud, classify_file, default_model_path, load_default_model, model_feature_config  # noqa: F401
from .metrics import evaluate, format_report, save_confusion_png  # noqa: F401
from .model import ESTIMATORS, PointClassifier, feature_mismatch, load_model  # noqa: F401
from .train import LabelledScene, TrainResult, parse_label_map, prepare_scene, train_model, train_to_files  # noqa: F401

__all__ = [
    "PointClassifier",
    "load_model",
    "load_default_model",
    "classify_cloud",
    "classify_file",
    "train_to_files",
    "default_model_path",
    "model_feature_config",
    "train_model",
    "prepare_scene",
    "parse_label_map",
    "TrainResult",
    "LabelledScene",
    "evaluate",
    "format_report",
    "save_confusion_png",
    "ESTIMATORS",
    "feature_mismatch",
]
