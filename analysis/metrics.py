"""Per-class precision, recall, F1 and the confusion matrix, per 150 Hz sample."""

import numpy as np
from sklearn.metrics import confusion_matrix, precision_recall_fscore_support


def classification(y_true: np.ndarray, y_pred: np.ndarray, classes: list[str]) -> dict:
    """Per-class scores and the confusion matrix (rows: labelled, columns: predicted).

    A class that no sample of the split is labelled with has no recall and no F1: they
    are None (shown as "–", never as 0), and it is listed under `absent`; its precision
    is 0 if the model predicted it anyway, else None. The macro F1 is the mean over the
    classes present. `support` says how many labelled samples each class had.
    """
    labels = list(range(len(classes)))
    # per-class arrays (average=None); the stubs type each as float | array, or None
    p, r, f, s = (
        np.asarray(v)
        for v in precision_recall_fscore_support(y_true, y_pred, labels=labels, zero_division=0)
    )
    cm = confusion_matrix(y_true, y_pred, labels=labels)
    predicted = cm.sum(axis=0)
    per_class = {}
    for i, c in enumerate(classes):
        present = bool(s[i])
        per_class[c] = {
            "precision": float(p[i]) if present or predicted[i] else None,
            "recall": float(r[i]) if present else None,
            "f1": float(f[i]) if present else None,
            "support": int(s[i]),
        }
    present_f1 = [float(f[i]) for i in labels if s[i]]
    return {
        "classes": list(classes),
        "per_class": per_class,
        "absent": [c for i, c in enumerate(classes) if not s[i]],
        "macro_f1": float(np.mean(present_f1)) if present_f1 else None,
        "accuracy": float(np.mean(np.asarray(y_true) == np.asarray(y_pred)))
        if len(y_true)
        else 0.0,
        "confusion": cm.astype(int).tolist(),
        "samples": int(len(y_true)),
    }


def f1_text(score: dict) -> str:
    """A class's F1 for a line of output: "–" where the class is absent from the split."""
    return "– (absent)" if score.get("f1") is None else f"{score['f1']:.3f}"
