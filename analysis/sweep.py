"""A sweep's inputs, computed once per dataset and shared by every fit of the sweep.

Every (sensor set, model) of an ablation or of the combinations, in every fold, reads
the same things: the dataset's feature columns min–max normalised, and for the forest
the |FFT| of the IMU's causal windows. `prepare` computes them once per dataset (or
fold) into `.npy` files in a scratch folder and opens them memory-mapped, so the local
worker processes share the same pages instead of each getting a copy, and a task only
picks columns. The values are exactly those `analysis.fit` and `analysis.evaluate`
compute for one model (the same functions over the same rows, batched the same way),
so a sweep gives the same models and the same numbers whichever path it takes.
"""

import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from analysis.data import Data
from analysis.events import EventConfig
from analysis.filters import majority
from analysis.forest import PREDICT_CHUNK, make_forest
from analysis.scaling import MinMax
from analysis.sensors import columns, sensor_columns, sensor_set
from analysis.settings import ForestConfig, LSTMConfig
from analysis.windows import fft_features, other_features, strided_rows, trial_batches

EVERY_ROW = 0  # the stride key of a split's FFT over all its rows (what predictions read)


@dataclass
class SplitInputs:
    """One split, normalised: `Xn[:, j]` is feature j in [0, 1] (training min and max).

    `fft[(window, stride)]` is the |FFT| of the IMU columns' windows at `rows[(window,
    stride)]` (stride `EVERY_ROW`: every row), as `fft_features` gives it.
    """

    Xn: np.ndarray
    y: np.ndarray
    groups: np.ndarray
    trial_ids: list[str]
    t_s: np.ndarray
    fft: dict[tuple[int, int], np.ndarray] = field(default_factory=dict)
    rows: dict[tuple[int, int], np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.y)


@dataclass
class SweepInputs:
    """What every task of a sweep on one dataset (or fold) reads; see the module."""

    names: list[str]
    features: list[dict]
    classes: list[str]
    periodic: list[str]
    splits: dict[str, SplitInputs]
    info: dict = field(default_factory=dict)

    def column_index(self, names: list[str]) -> list[int]:
        return [self.names.index(n) for n in names]


def prepare(
    data: Data,
    configs: dict,
    splits: tuple[str, ...],
    folder: Path,
    tag: str = "data",
) -> SweepInputs:
    """Normalise every split once and compute the forest's FFT windows once per setting.

    `configs` ({kind: config}) says which windows the forest needs: its training rows
    (every `stride`-th window) on `train`, every row of each split in `splits`. Arrays
    go to `folder` (it must exist) as `<tag>-…` files and come back memory-mapped.
    """
    data.split("train")  # a dataset without one is named here, before any work
    names = data.feature_names
    scaler = MinMax.from_manifest(data.normalisation, names)
    periodic = sensor_columns(data.features, "imu")
    p_index = [names.index(n) for n in periodic]
    forests = [c for c in configs.values() if isinstance(c, ForestConfig)]
    out = {}
    for name, split in data.splits.items():
        if name != "train" and name not in splits:
            continue
        if name == "train":  # fitted in the order `analysis.fit` fits it
            split = split.in_content_order()
        Xn = _mapped(folder / f"{tag}-{name}-X.npy", scaler.apply(split.X))
        s = SplitInputs(Xn, split.y, split.groups, split.trial_ids, split.t_s)
        if periodic:
            P = np.ascontiguousarray(Xn[:, p_index])
            for cfg in forests:
                keys = [(cfg.window, cfg.stride)] if name == "train" else []
                keys += [(cfg.window, EVERY_ROW)] if name in splits else []
                for key in keys:
                    if key in s.fft:
                        continue
                    rows, F = _windows(P, split.groups, *key)
                    s.rows[key] = rows
                    s.fft[key] = _mapped(folder / f"{tag}-{name}-fft{key[0]}-{key[1]}.npy", F)
        out[name] = s
    return SweepInputs(names, list(data.features), list(data.classes), periodic, out, data.info)


@contextmanager
def scratch() -> Iterator[Path]:
    """A scratch folder for a sweep's arrays (in TMPDIR), removed when the sweep ends."""
    with tempfile.TemporaryDirectory(prefix="rig-sweep-") as folder:
        yield Path(folder)


def _windows(P: np.ndarray, groups: np.ndarray, window: int, stride: int):
    """(rows, |FFT|) as `fit_forest` (strided rows) and `predict_forest` (every row) make them."""
    none = np.empty((len(groups), 0), dtype=np.float32)
    if stride != EVERY_ROW:
        rows = strided_rows(groups, stride)
        return rows, fft_features(P, none, groups, window, rows)
    parts = [
        fft_features(P[a:b], none[a:b], groups[a:b], window)
        for a, b in trial_batches(groups, PREDICT_CHUNK)
    ]
    bins = window // 2 + 1
    F = np.concatenate(parts) if parts else np.empty((0, P.shape[1] * bins), np.float32)
    return np.arange(len(groups)), F


def _mapped(path: Path, array: np.ndarray) -> np.ndarray:
    np.save(path, np.ascontiguousarray(array))
    return np.load(path, mmap_mode="r")


def run_task(task, inputs: SweepInputs, jobs: int, events: EventConfig | None) -> dict:
    """Fit one (sensor set, model) on the shared inputs and score it on `task.splits`.

    Only numbers come back (and, if the task keeps them, the predictions as int8).
    """
    from analysis.train import score

    sensors = sensor_set(task.sensors)
    periodic, other = columns(inputs.features, sensors)
    cfg = task.config
    train = inputs.splits["train"]
    n_classes = len(inputs.classes)
    start = time.perf_counter()
    if task.kind == "rf":
        key = (cfg.window, cfg.stride)
        rows = train.rows[key] if periodic else strided_rows(train.groups, cfg.stride)
        forest = make_forest(cfg, jobs)
        X = _forest_matrix(inputs, train, cfg, key, rows, periodic, other)
        forest.fit(X, train.y[rows])
        rows_fitted, history = len(rows), None
    else:
        X = np.ascontiguousarray(train.Xn[:, inputs.column_index(periodic + other)])
        state, history = _fit_lstm(X, train, n_classes, cfg, jobs)
        rows_fitted = -(-len(train) // cfg.subsample)
    out = {
        "sensors": task.sensors,
        "kind": task.kind,
        "fold": task.fold,
        "fit_seconds": round(time.perf_counter() - start, 3),
        "rows_fitted": int(rows_fitted),
        "history": history,
        "splits": {},
        "predictions": {},
    }
    for split in task.splits:
        if split not in inputs.splits:
            continue
        s = inputs.splits[split]
        if task.kind == "rf":
            raw = _predict_forest(forest, inputs, s, cfg, periodic, other, jobs)
        else:
            raw = _predict_lstm(state, inputs, s, cfg, periodic + other, n_classes)
        y_pred = majority(raw, s.groups, n_classes, cfg.filter)
        ev = score(split, s.y, s.groups, s.trial_ids, s.t_s, inputs.classes, y_pred, events)
        out["splits"][split] = ev.summary()
        if task.keep_predictions:
            out["predictions"][split] = ev.y_pred.astype(np.int8)
    return out


def _forest_matrix(
    inputs, s: SplitInputs, cfg: ForestConfig, key, rows, periodic, other, a=0, b=None
):
    """The forest's input rows `rows[a:b]`: the IMU's |FFT| columns, then the others.

    The others' columns come from `other_features`, the function `fft_features` calls.
    """
    b = len(rows) if b is None else b
    blocks = [s.fft[key][a:b]] if periodic else []
    if other:
        X = np.ascontiguousarray(s.Xn[:, inputs.column_index(other)])
        blocks.append(other_features(X, s.groups, cfg.window, rows[a:b], cfg.others))
    return np.hstack(blocks) if len(blocks) > 1 else np.ascontiguousarray(blocks[0])


def _predict_forest(forest, inputs, s, cfg: ForestConfig, periodic, other, jobs) -> np.ndarray:
    forest.n_jobs = jobs
    key = (cfg.window, EVERY_ROW)
    rows = s.rows.get(key, np.arange(len(s)))
    out = np.empty(len(s), dtype=np.int64)
    for a in range(0, len(s), PREDICT_CHUNK):
        b = min(a + PREDICT_CHUNK, len(s))
        X = _forest_matrix(inputs, s, cfg, key, rows, periodic, other, a, b)
        out[a:b] = forest.predict(X)
    return out


def _fit_lstm(X, train: SplitInputs, n_classes: int, cfg: LSTMConfig, jobs: int):
    import os

    from analysis.lstm import fit_lstm

    threads = (os.cpu_count() or 1) if jobs < 0 else max(1, jobs)
    return fit_lstm(X, train.y, train.groups, n_classes, cfg, None, threads)


def _predict_lstm(state, inputs, s: SplitInputs, cfg: LSTMConfig, names, n_classes):
    from analysis.lstm import predict_lstm

    X = np.ascontiguousarray(s.Xn[:, inputs.column_index(names)])
    return predict_lstm(state, X, s.groups, n_classes, cfg, "cpu")
