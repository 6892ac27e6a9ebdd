"""Compile the classifier's kernels ahead of their first use (``python -m scan2ifc.classify.warm``).

On a cold kernel cache the first classification spends most of its time
compiling. The feature kernels are needed first and the forest and smoothing
kernels last, so :func:`scan2ifc._jit.notice_if_cold` starts this module in a
second process that compiles the last ones, on tiny inputs of the very types
the classification passes, while the first process compiles the features: on
two cores the wait is shorter by what this process compiles. Numba's cache
writes are atomic, and a kernel found in the cache is loaded, not compiled
again, so the two processes never disagree; at worst both compile one kernel.
"""

from __future__ import annotations

import numpy as np

from ..types import FeatureTable
from .apply import load_default_model
from .smooth import smooth_winners


def warm_default_model(rows: int = 64) -> None:
    """Run the default model's prediction and smoothing once on ``rows`` made-up representatives."""
    model = load_default_model()
    rng = np.random.default_rng(0)
    values = rng.random((rows, len(model.feature_names_in_)), dtype=np.float32)
    _, votes = model.predict_votes(FeatureTable(values, tuple(model.feature_names_in_)))
    points = (rng.random((rows, 3), dtype=np.float32) * 2.0).astype(np.float32)
    radius = float((getattr(model, "metadata_", None) or {}).get("smooth_radius") or 0.1)
    smooth_winners(points, votes, radius)


if __name__ == "__main__":
    warm_default_model()
