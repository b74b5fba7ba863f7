"""The paper's post-classification filter: a causal majority vote over 15 samples."""

import numpy as np

from analysis.windows import window_view

PAPER_WINDOW = 15


def majority(pred: np.ndarray, groups: np.ndarray, n_classes: int, window: int = PAPER_WINDOW):
    """Each sample's class becomes the most frequent class of its trial's last `window`.

    Causal: sample i votes over samples i-window+1 … i of its own trial; the first samples
    of a trial vote over what there is (the trial is edge-padded with its first sample,
    as the model windows are). A tie goes to the sample's own class when it is among the
    tied, else to the lowest class code. `window` 0 or 1 returns `pred` unchanged.
    """
    pred = np.asarray(pred, dtype=np.int64)
    if window <= 1 or len(pred) == 0:
        return pred.copy()
    onehot = np.eye(n_classes, dtype=np.int32)[pred]
    view, first = window_view(onehot, groups, window)  # (rows, classes, window)
    counts = view[first].sum(axis=-1) * 2 + onehot  # own class wins a tie
    return counts.argmax(axis=1).astype(np.int64)
