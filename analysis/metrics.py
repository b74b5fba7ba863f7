"""Per-class precision, recall, F1 and the confusion matrix, per 150 Hz sample."""

import numpy as np
from sklearn.metrics import confusion_matrix, precision_recall_fscore_support


def classification(y_true: np.ndarray, y_pred: np.ndarray, classes: list[str]) -> dict:
    """Per-class scores and the confusion matrix (rows: labelled, columns: predicted).

    A class with no labelled and no predicted sample scores 0 (scikit-learn's
    `zero_division=0`); `support` says how many labelled samples each class had.
    """
    labels = list(range(len(classes)))
    p, r, f, s = precision_recall_fscore_support(y_true, y_pred, labels=labels, zero_division=0)
    cm = confusion_matrix(y_true, y_pred, labels=labels)
    per_class = {
        c: {
            "precision": float(p[i]),
            "recall": float(r[i]),
            "f1": float(f[i]),
            "support": int(s[i]),
        }
        for i, c in enumerate(classes)
    }
    return {
        "classes": list(classes),
        "per_class": per_class,
        "macro_f1": float(np.mean(f)),
        "accuracy": float(np.mean(np.asarray(y_true) == np.asarray(y_pred)))
        if len(y_true)
        else 0.0,
        "confusion": cm.astype(int).tolist(),
        "samples": int(len(y_true)),
    }
