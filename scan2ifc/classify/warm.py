"""Compile the classifier's kernels ahead of their first use (``python -m scan2ifc.classify.warm``).

On a cold kernel cache the first classification spends much of its time
compiling. :func:`scan2ifc._jit.notice_if_cold` starts this module in a second
process when the pipeline starts, before the scan is read. It compiles the
kernels the classification needs last, in the reverse of the order it needs
them (the surface-context and column-gap features, then the forest and the
smoothing), on tiny inputs of the very types the classification passes,
while the first process reads, levels and compiles the first feature kernels:
on two cores the wait is shorter by what this process compiles. Numba's cache
writes are atomic, and a kernel found in the cache is loaded, not compiled
again, so the two processes never disagree; at worst both compile one kernel.
"""

from __future__ import annotations

import numpy as np

from ..features import compute as C
from ..features import context
from ..types import FeatureTable
from .apply import load_default_model
from .smooth import smooth_winners


def warm_late_features(rows: int = 64) -> None:
    """Run the feature stage's last kernels once on ``rows`` made-up points (float32, as the stage's)."""
    rng = np.random.default_rng(0)
    pts = (rng.random((rows, 3), dtype=np.float32) * 2.0).astype(np.float32)
    flags = rng.random(rows) < 0.5
    context.surface_sandwich(pts, flags, ~flags)
    C._column_gaps(pts, flags, 0.15, 0.05, 6.0)
    context.vertical_runs(pts, flags)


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
    warm_late_features()
    warm_default_model()
