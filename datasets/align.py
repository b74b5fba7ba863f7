"""Put every stream on the 150 Hz board timeline.

Sample and hold: at each board sample, the latest value logged at or before it. Before a
stream's first message there is nothing to hold, so the first value is used (and the
count of such samples is returned, so a build can report it).
"""

import numpy as np


def hold_index(source_t: np.ndarray, target_t: np.ndarray) -> tuple[np.ndarray, int]:
    """Index into `source_t` of the latest sample at or before each target time."""
    if len(source_t) == 0:
        raise ValueError("nothing to hold: the source stream is empty")
    idx = np.searchsorted(source_t, target_t, side="right") - 1
    early = int(np.count_nonzero(idx < 0))
    return np.maximum(idx, 0), early


def hold(source_t: np.ndarray, values: np.ndarray, target_t: np.ndarray) -> np.ndarray:
    """`values` (first axis along `source_t`) held onto `target_t`."""
    idx, _ = hold_index(source_t, target_t)
    return np.asarray(values)[idx]
