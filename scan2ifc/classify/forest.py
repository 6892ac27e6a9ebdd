"""A compact, pickle-free tree ensemble that predicts with numba.

scikit-learn's trees are converted into flat arrays (one row per node, all
trees concatenated) that are saved as plain numeric arrays and predicted by a
compiled loop. This is what makes a model file safe to exchange (nothing in it
can execute) and prediction fast (a 100-tree scikit-learn forest predicts
about 0.18 M points/s on this kind of data; the flat loop several times that).

Layout
------
``feature`` (N,) int32 : split feature of each node, -1 for a leaf.
``threshold`` (N,) float32 : go left when ``x[feature] <= threshold``. The
    float64 thresholds of scikit-learn are rounded *down* to float32, which
    gives exactly the same decisions for float32 inputs.
``left``, ``right`` (N,) int32 : children (absolute node indices); for a leaf
    ``left`` is its row in ``leaf_values``. Children always come after their
    parent, so every walk ends.
``roots`` (T,) int32 : the root node of each tree.
``leaf_values`` (L, C) float32 : class probabilities (``kind="mean"``: the
    prediction is their mean over trees) or raw scores (``kind="softmax"``:
    the prediction is the softmax of their sum plus ``baseline``; with one
    column, the logistic function of it for the second class).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numba as nb
import numpy as np

from .._jit import parallel_range
from ..errors import ModelError

KINDS = ("mean", "softmax")


@dataclass(frozen=True, eq=False)
class TreeEnsemble:
    """Flat arrays of a tree ensemble (see the module docstring)."""

    kind: str
    feature: np.ndarray
    threshold: np.ndarray
    left: np.ndarray
    right: np.ndarray
    roots: np.ndarray
    leaf_values: np.ndarray
    baseline: np.ndarray
    n_features: int

    @property
    def n_classes(self) -> int:
        return self.leaf_values.shape[1] if self.kind == "mean" or self.leaf_values.shape[1] > 1 else 2

    @property
    def n_trees(self) -> int:
        return len(self.roots)

    @property
    def n_nodes(self) -> int:
        return len(self.feature)

    @cached_property
    def packed_nodes(self) -> np.ndarray:
        """(N, 4) int32 rows of feature, threshold bits, left, right: one cache line per visited node."""
        nodes = np.empty((self.n_nodes, 4), np.int32)
        nodes[:, 0] = self.feature
        nodes[:, 1] = self.threshold.view(np.int32)
        nodes[:, 2] = self.left
        nodes[:, 3] = self.right
        return nodes

    def arrays(self) -> dict:
        return {
            "feature": self.feature, "threshold": self.threshold, "left": self.left, "right": self.right,
            "roots": self.roots, "leaf_values": self.leaf_values, "baseline": self.baseline,
        }

    def validate(self, where: str = "model") -> None:
        """Check the structure so that a walk can neither leave the arrays nor loop.

        Raises :class:`ModelError` on the first problem found.
        """
        def bad(msg):
            raise ModelError(f"{where}: invalid tree ensemble: {msg}")

        if self.kind not in KINDS:
            bad(f"unknown kind {self.kind!r}")
        n = self.n_nodes
        for name, arr, dt in (("feature", self.feature, np.int32), ("threshold", self.threshold, np.float32),
                              ("left", self.left, np.int32), ("right", self.right, np.int32)):
            if arr.dtype != dt or arr.shape != (n,):
                bad(f"{name} must be ({n},) {np.dtype(dt).name}, got {arr.shape} {arr.dtype}")
        if self.roots.dtype != np.int32 or self.roots.ndim != 1 or len(self.roots) == 0:
            bad("roots must be a non-empty int32 vector")
        lv = self.leaf_values
        if lv.dtype != np.float32 or lv.ndim != 2 or lv.shape[1] < 1:
            bad("leaf_values must be (L, C) float32")
        if self.baseline.dtype != np.float32 or self.baseline.shape != (lv.shape[1],):
            bad("baseline must be (C,) float32")
        if not (np.isfinite(lv).all() and np.isfinite(self.baseline).all()):
            bad("non-finite leaf values")
        if np.isnan(self.threshold).any():
            bad("NaN thresholds")
        if self.n_features < 1 or (self.feature >= self.n_features).any() or (self.feature < -1).any():
            bad("split feature out of range")
        if ((self.roots < 0) | (self.roots >= n)).any():
            bad("root out of range")
        leaf = self.feature < 0
        idx = np.arange(n)
        inner = ~leaf
        if ((self.left[inner] <= idx[inner]) | (self.right[inner] <= idx[inner])).any():
            bad("a child does not come after its parent")
        if ((self.left[inner] >= n) | (self.right[inner] >= n)).any():
            bad("child out of range")
        if ((self.left[leaf] < 0) | (self.left[leaf] >= len(lv))).any():
            bad("leaf value index out of range")


def _round_down_f32(t: np.ndarray) -> np.ndarray:
    """Largest float32 <= t: ``x <= t`` and ``x <= t32`` agree for every float32 x."""
    t32 = t.astype(np.float32)
    over = t32.astype(np.float64) > t
    t32[over] = np.nextafter(t32[over], np.float32(-np.inf))
    return t32


def _append_tree(parts, left, right, feature, threshold, leaf_values, node0, leaf0):
    """Add one tree (nodes in an order where children follow parents) to ``parts``."""
    left = np.asarray(left, np.int64)
    right = np.asarray(right, np.int64)
    is_leaf = left < 0
    n = len(left)
    leaf_row = np.cumsum(is_leaf) - 1 + leaf0
    f = np.where(is_leaf, -1, feature).astype(np.int32)
    thr = np.where(is_leaf, 0.0, threshold).astype(np.float64)
    lft = np.where(is_leaf, leaf_row, left + node0).astype(np.int32)
    rgt = np.where(is_leaf, -1, right + node0).astype(np.int32)
    parts["feature"].append(f)
    parts["threshold"].append(_round_down_f32(thr))
    parts["left"].append(lft)
    parts["right"].append(rgt)
    parts["leaf_values"].append(np.asarray(leaf_values, np.float32)[is_leaf])
    parts["roots"].append(node0)
    return node0 + n, leaf0 + int(is_leaf.sum())


def _assemble(kind, parts, baseline, n_features) -> TreeEnsemble:
    ens = TreeEnsemble(
        kind=kind,
        feature=np.concatenate(parts["feature"]),
        threshold=np.concatenate(parts["threshold"]),
        left=np.concatenate(parts["left"]),
        right=np.concatenate(parts["right"]),
        roots=np.asarray(parts["roots"], np.int32),
        leaf_values=np.ascontiguousarray(np.concatenate(parts["leaf_values"]), dtype=np.float32),
        baseline=np.asarray(baseline, np.float32),
        n_features=int(n_features),
    )
    ens.validate("converted estimator")
    return ens


def from_sklearn(est) -> TreeEnsemble:
    """Convert a fitted DecisionTree-, RandomForest- or HistGradientBoostingClassifier."""
    from sklearn.ensemble import ExtraTreesClassifier, HistGradientBoostingClassifier, RandomForestClassifier
    from sklearn.tree import DecisionTreeClassifier

    parts = {k: [] for k in ("feature", "threshold", "left", "right", "leaf_values", "roots")}
    node0 = leaf0 = 0
    if isinstance(est, (DecisionTreeClassifier, RandomForestClassifier, ExtraTreesClassifier)):
        trees = [est] if isinstance(est, DecisionTreeClassifier) else est.estimators_
        c = len(est.classes_)
        for t in trees:
            tr = t.tree_
            v = tr.value[:, 0, :].astype(np.float64)
            s = v.sum(axis=1, keepdims=True)
            v = np.divide(v, s, out=np.full_like(v, 1.0 / c), where=s > 0)
            node0, leaf0 = _append_tree(parts, tr.children_left, tr.children_right, tr.feature, tr.threshold, v, node0, leaf0)
        return _assemble("mean", parts, np.zeros(c), est.n_features_in_)
    if isinstance(est, HistGradientBoostingClassifier):
        if est.is_categorical_ is not None and np.any(est.is_categorical_):
            raise ModelError("categorical features are not supported in the compact format")
        k = est.n_trees_per_iteration_
        # every iteration has k trees, one per raw-score column; a tree adds to column j only
        for it in est._predictors:
            for j, pred in enumerate(it):
                nodes = pred.nodes
                lv = np.zeros((len(nodes), k))
                lv[:, j] = nodes["value"]
                is_leaf = nodes["is_leaf"].astype(bool)
                left = np.where(is_leaf, -1, nodes["left"].astype(np.int64))
                right = np.where(is_leaf, -1, nodes["right"].astype(np.int64))
                node0, leaf0 = _append_tree(parts, left, right, nodes["feature_idx"], nodes["num_threshold"], lv, node0, leaf0)
        return _assemble("softmax", parts, np.asarray(est._baseline_prediction).reshape(-1), est.n_features_in_)
    raise ModelError(f"cannot convert a {type(est).__name__} to the compact tree format")


#: rows per block of the prediction kernels (a block walks tree by tree)
_BLOCK = 256


@nb.njit(cache=True, inline="always")
def _walk_group(X, rows, g0, m, nodes, nodes_f, root, cur):
    """Walk rows ``rows[g0:g0 + m]`` of ``X`` side by side down one tree; ``cur`` ends at their leaves."""
    for k in range(m):
        cur[k] = root
    walking = True
    while walking:
        walking = False
        for k in range(m):
            node = cur[k]
            f = nodes[node, 0]
            if f >= 0:
                # columns 2 and 3 are the left and right child; NaN goes right
                cur[k] = nodes[node, 3 - np.int32(X[rows[g0 + k], f] <= nodes_f[node, 1])]
                walking = True


def _predict(X, nodes, nodes_f, roots, leaf_values, baseline, softmax, out):
    parallel_range(_predict_range, (X.shape[0] + _BLOCK - 1) // _BLOCK, X=X, nodes=nodes, nodes_f=nodes_f, roots=roots,
                   leaf_values=leaf_values, baseline=baseline, softmax=softmax, out=out)


@nb.njit(cache=True, nogil=True)
def _predict_range(b_lo, b_hi, X, nodes, nodes_f, roots, leaf_values, baseline, softmax, out):
    # A walk down a deep tree is a chain of dependent loads, so one walk at a
    # time leaves the core waiting on memory. Walking a group of rows through
    # the same tree side by side keeps several loads in flight (2-3x faster
    # here), and a block of rows tree by tree keeps that tree's nodes in cache.
    n = X.shape[0]
    c = leaf_values.shape[1]
    nt = len(roots)
    block = _BLOCK
    group = 8
    for b in range(b_lo, b_hi):
        i0 = b * block
        i1 = min(n, i0 + block)
        acc = np.zeros((i1 - i0, c))
        rows = np.arange(i0, i1)
        cur = np.empty(group, np.int32)
        for t in range(nt):
            for g0 in range(0, i1 - i0, group):
                m = min(i1 - i0, g0 + group) - g0
                _walk_group(X, rows, g0, m, nodes, nodes_f, roots[t], cur)
                for k in range(m):
                    row = nodes[cur[k], 2]
                    for j in range(c):
                        acc[g0 + k, j] += leaf_values[row, j]
        for i in range(i0, i1):
            a = acc[i - i0]
            if softmax:
                if c == 1:
                    z = a[0] + baseline[0]
                    p1 = 1.0 / (1.0 + np.exp(-z))
                    out[i, 0] = 1.0 - p1
                    out[i, 1] = p1
                else:
                    mx = -np.inf
                    for j in range(c):
                        a[j] += baseline[j]
                        if a[j] > mx:
                            mx = a[j]
                    s = 0.0
                    for j in range(c):
                        a[j] = np.exp(a[j] - mx)
                        s += a[j]
                    for j in range(c):
                        out[i, j] = a[j] / s
            else:
                for j in range(c):
                    out[i, j] = a[j] / nt


def _predict_classes(X, nodes, nodes_f, roots, leaf_values, out, votes):
    parallel_range(_predict_classes_range, (X.shape[0] + _BLOCK - 1) // _BLOCK, X=X, nodes=nodes, nodes_f=nodes_f,
                   roots=roots, leaf_values=leaf_values, out=out, votes=votes)


@nb.njit(cache=True, nogil=True)
def _predict_classes_range(b_lo, b_hi, X, nodes, nodes_f, roots, leaf_values, out, votes):
    # As _predict for an averaging ensemble, but a row leaves the walk as soon as
    # its most probable class is settled: each tree adds at most 1 to a class,
    # so when the leader is ahead of the runner-up by more than the trees left,
    # no outcome of those trees can change the argmax. Most points of a scan
    # (the middle of a wall, a floor) are settled by about half the trees.
    n = X.shape[0]
    c = leaf_values.shape[1]
    nt = len(roots)
    block = _BLOCK
    group = 8
    for b in range(b_lo, b_hi):
        i0 = b * block
        i1 = min(n, i0 + block)
        acc = np.zeros((i1 - i0, c))
        walked = np.full(i1 - i0, nt)
        active = np.arange(i0, i1)
        na = i1 - i0
        cur = np.empty(group, np.int32)
        for t in range(nt):
            for g0 in range(0, na, group):
                m = min(na, g0 + group) - g0
                _walk_group(X, active, g0, m, nodes, nodes_f, roots[t], cur)
                for k in range(m):
                    row = nodes[cur[k], 2]
                    r = active[g0 + k] - i0
                    for j in range(c):
                        acc[r, j] += leaf_values[row, j]
            left = nt - 1 - t
            # no row can be settled before half the trees are walked; from
            # there on, check after every tree (a unanimous row leaves after
            # nt // 2 + 1 trees instead of up to 3 more)
            if left > 0 and 2 * (t + 1) > nt:
                keep = 0
                for a in range(na):
                    r = active[a] - i0
                    best = -1.0
                    second = -1.0
                    for j in range(c):
                        v = acc[r, j]
                        if v > best:
                            second = best
                            best = v
                        elif v > second:
                            second = v
                    if best - second <= left + 1e-6:
                        active[keep] = active[a]
                        keep += 1
                    else:
                        walked[r] = t + 1
                na = keep
                if na == 0:
                    break
        for i in range(i0, i1):
            best = 0
            for j in range(1, c):
                if acc[i - i0, j] > acc[i - i0, best]:
                    best = j
            out[i] = best
            for j in range(c):
                votes[i, j] = acc[i - i0, j] / walked[i - i0]


def predict_classes(ens: TreeEnsemble, X: np.ndarray, chunk_size: int = 1_000_000, *, votes: bool = False):
    """Column index (n,) int64 of the most probable class of each float32 row of ``X``.

    The same as ``argmax(predict_proba(ens, X), axis=1)`` (first column on
    ties; a near tie may fall the other way, the probabilities being summed in
    another order), faster for an averaging ensemble, whose walk stops early
    once the winner is settled.

    With ``votes=True`` also returns (n, c) float32 class shares over the trees
    each row walked: the probabilities where the winner was not clear (every
    tree walked), an estimate from at least half the trees where it was. Good
    for smoothing, whose outcome turns on the unclear rows.
    """
    X = np.ascontiguousarray(X, dtype=np.float32)
    if ens.kind != "mean":
        p = predict_proba(ens, X, chunk_size)
        return (np.argmax(p, axis=1), p) if votes else np.argmax(p, axis=1)
    if X.ndim != 2 or X.shape[1] != ens.n_features:
        raise ModelError(f"the model expects {ens.n_features} feature columns, got {X.shape[1] if X.ndim == 2 else X.shape}")
    out = np.empty(len(X), np.int64)
    share = np.empty((len(X) if votes else min(len(X), chunk_size), ens.n_classes), np.float32)
    nodes = ens.packed_nodes
    for a in range(0, len(X), chunk_size):
        b = min(a + chunk_size, len(X))
        _predict_classes(X[a:b], nodes, nodes.view(np.float32), ens.roots, ens.leaf_values, out[a:b],
                         share[a:b] if votes else share[: b - a])
    return (out, share) if votes else out


def predict_proba(ens: TreeEnsemble, X: np.ndarray, chunk_size: int = 1_000_000) -> np.ndarray:
    """Class probabilities (n, n_classes) float32 of float32 rows ``X`` (n, n_features)."""
    X = np.ascontiguousarray(X, dtype=np.float32)
    if X.ndim != 2 or X.shape[1] != ens.n_features:
        raise ModelError(f"the model expects {ens.n_features} feature columns, got {X.shape[1] if X.ndim == 2 else X.shape}")
    out = np.empty((len(X), ens.n_classes), np.float32)
    nodes = ens.packed_nodes
    for a in range(0, len(X), chunk_size):
        b = min(a + chunk_size, len(X))
        _predict(X[a:b], nodes, nodes.view(np.float32), ens.roots, ens.leaf_values,
                 ens.baseline, ens.kind == "softmax", out[a:b])
    return out
