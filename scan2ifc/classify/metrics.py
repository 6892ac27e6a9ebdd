"""Segmentation metrics: accuracy, per-class precision, recall, F1, IoU, confusion matrix.

Definitions (thesis eqs. 5-7), per class from the confusion matrix:
precision = TP / (TP + FP), recall = TP / (TP + FN), F1 = 2 P R / (P + R),
IoU = TP / (TP + FP + FN); 0 where a denominator is 0.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..constants import STAIR_LABELS, Label


def _name(code: int) -> str:
    return Label(code).name.lower() if code in Label._value2member_map_ else str(code)


def confusion(y_true, y_pred, classes) -> np.ndarray:
    """(c, c) int64 counts: rows true class, columns predicted class (codes in ``classes``)."""
    classes = np.asarray(classes, np.int64)
    lut = np.full(256, -1, np.int64)
    lut[classes] = np.arange(len(classes))
    t = lut[np.asarray(y_true, np.int64)]
    p = lut[np.asarray(y_pred, np.int64)]
    ok = (t >= 0) & (p >= 0)
    c = len(classes)
    return np.bincount(t[ok] * c + p[ok], minlength=c * c).reshape(c, c)


def _prf(tp, fp, fn):
    prec = tp / (tp + fp) if tp + fp else 0.0
    rec = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
    iou = tp / (tp + fp + fn) if tp + fp + fn else 0.0
    return prec, rec, f1, iou


def evaluate(y_true, y_pred, classes=None) -> dict:
    """Metrics of predicted class codes against true ones (JSON-ready dict).

    ``stair_instance`` scores Stair and Railing together as one class.
    """
    y_true = np.asarray(y_true)
    y_pred = np.asarray(y_pred)
    if classes is None:
        classes = np.union1d(np.unique(y_true), np.unique(y_pred))
    classes = [int(c) for c in classes]
    cm = confusion(y_true, y_pred, classes)
    per = {}
    for i, c in enumerate(classes):
        tp = int(cm[i, i])
        fp = int(cm[:, i].sum() - tp)
        fn = int(cm[i, :].sum() - tp)
        p, r, f, iou = _prf(tp, fp, fn)
        per[_name(c)] = {"code": c, "precision": p, "recall": r, "f1": f, "iou": iou, "support": int(cm[i].sum())}
    total = int(cm.sum())
    stair = np.isin(y_true, [int(s) for s in STAIR_LABELS])
    stair_p = np.isin(y_pred, [int(s) for s in STAIR_LABELS])
    tp = int((stair & stair_p).sum())
    p, r, f, iou = _prf(tp, int((~stair & stair_p).sum()), int((stair & ~stair_p).sum()))
    return {
        "accuracy": float(np.trace(cm) / total) if total else 0.0,
        "n_points": total,
        "classes": classes,
        "per_class": per,
        "stair_instance": {"precision": p, "recall": r, "f1": f, "iou": iou, "support": int(stair.sum())},
        "mean_iou": float(np.mean([v["iou"] for v in per.values() if v["support"]])) if per else 0.0,
        "confusion_matrix": cm.tolist(),
    }


def format_report(m: dict) -> str:
    """A plain-text table of :func:`evaluate`'s result."""
    lines = [f"overall accuracy {m['accuracy']:.4f}   mean IoU {m['mean_iou']:.4f}   points {m['n_points']}", ""]
    lines.append(f"{'class':<16}{'precision':>10}{'recall':>10}{'f1':>10}{'iou':>10}{'support':>11}")
    rows = list(m["per_class"].items()) + [("stair+railing", m["stair_instance"])]
    for name, v in rows:
        lines.append(f"{name:<16}{v['precision']:>10.4f}{v['recall']:>10.4f}{v['f1']:>10.4f}{v['iou']:>10.4f}{v['support']:>11d}")
    lines += ["", "confusion matrix (rows true, columns predicted)"]
    names = [_name(c)[:9] for c in m["classes"]]
    lines.append(" " * 12 + "".join(f"{n:>10}" for n in names))
    for n, row in zip(names, m["confusion_matrix"]):
        lines.append(f"{n:<12}" + "".join(f"{v:>10d}" for v in row))
    return "\n".join(lines)


def save_confusion_png(m: dict, path) -> Path:
    """Plot the row-normalised confusion matrix to a PNG (matplotlib, Agg)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt


    cm = np.asarray(m["confusion_matrix"], float)
    rows = cm.sum(axis=1, keepdims=True)
    norm = np.divide(cm, rows, out=np.zeros_like(cm), where=rows > 0)
    names = [_name(c) for c in m["classes"]]
    fig, ax = plt.subplots(figsize=(1.0 + 0.9 * len(names), 0.8 + 0.8 * len(names)))
    ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(len(names)), names, rotation=45, ha="right")
    ax.set_yticks(range(len(names)), names)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    for i in range(len(names)):
        for j in range(len(names)):
            ax.text(j, i, f"{norm[i, j]:.2f}", ha="center", va="center", fontsize=8,
                    color="white" if norm[i, j] > 0.5 else "black")
    ax.set_title(f"accuracy {m['accuracy']:.3f}")
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path
