"""The compact forest's two prediction kernels against scikit-learn's own forest."""

from __future__ import annotations

import numpy as np
from sklearn.ensemble import RandomForestClassifier

from scan2ifc.classify import forest


def _noisy_classes(n, seed):
    # four overlapping classes, so many rows are near ties and need every tree
    rng = np.random.default_rng(seed)
    y = rng.integers(0, 4, n)
    X = rng.normal(size=(n, 5)).astype(np.float32)
    X[:, 0] += y * 0.8
    X[:, 1] -= (y % 2) * 0.8
    return X, y


def test_early_stopping_classes_equal_the_full_vote():
    X, y = _noisy_classes(4000, 0)
    sk = RandomForestClassifier(n_estimators=23, max_depth=12, random_state=0).fit(X, y)
    ens = forest.from_sklearn(sk)
    Xt, _ = _noisy_classes(3001, 1)  # not a multiple of the kernel's block or group
    p = forest.predict_proba(ens, Xt)
    assert np.allclose(p, sk.predict_proba(Xt), atol=1e-5)
    full = np.argmax(p, axis=1)
    fast = forest.predict_classes(ens, Xt)
    # a row may differ only where the full vote is a tie to float rounding
    top2 = np.sort(p, axis=1)[:, -2:]
    differ = fast != full
    assert np.all(top2[differ, 1] - top2[differ, 0] < 1e-5)
    assert differ.mean() < 0.01
    assert np.mean(sk.predict(Xt) == ens_classes(ens, Xt, sk.classes_)) > 0.99


def ens_classes(ens, X, classes):
    return classes[forest.predict_classes(ens, X)]


def test_nan_goes_right_in_both_kernels():
    X = np.array([[0.0], [1.0], [0.0], [1.0]], np.float32)
    y = np.array([0, 1, 0, 1])
    ens = forest.from_sklearn(RandomForestClassifier(n_estimators=3, random_state=0, bootstrap=False).fit(X, y))
    q = np.array([[np.nan]], np.float32)
    assert forest.predict_classes(ens, q)[0] == 1 and np.argmax(forest.predict_proba(ens, q)[0]) == 1


def test_votes_estimate_the_probabilities():
    X, y = _noisy_classes(4000, 2)
    ens = forest.from_sklearn(RandomForestClassifier(n_estimators=16, max_depth=10, random_state=0).fit(X, y))
    Xt, _ = _noisy_classes(2000, 3)
    p = forest.predict_proba(ens, Xt)
    idx, share = forest.predict_classes(ens, Xt, votes=True)
    assert np.allclose(share.sum(axis=1), 1.0, atol=1e-5)
    assert np.array_equal(np.argmax(share, axis=1), idx)
    # a row stops after at least half the trees, so its shares stay near the full vote
    assert np.abs(share - p).max() < 0.5 and np.abs(share - p).mean() < 0.05
    assert np.array_equal(forest.predict_classes(ens, Xt), idx)
