"""Train a model on a dataset's training split; predict and score any split."""

import os
import platform
import time
from dataclasses import dataclass, field
from importlib import metadata

import numpy as np

from analysis.data import Data, digest
from analysis.errors import AnalysisError
from analysis.events import EventConfig, count_events
from analysis.forest import ForestConfig, fit_forest
from analysis.lstm import LSTMConfig, fit_lstm
from analysis.metrics import classification
from analysis.model import KINDS, GraspModel
from analysis.scaling import MinMax
from analysis.sensors import SensorSet, columns, sensor_set
from analysis.windows import fft_names, strided_rows

FORMAT = "rig-model/1"


def default_config(kind: str, seed: int = 0):
    if kind not in KINDS:
        raise AnalysisError(f"unknown model {kind!r}; models are {', '.join(KINDS)}")
    return ForestConfig(seed=seed) if kind == "rf" else LSTMConfig(seed=seed)


def fit(
    data: Data,
    sensors: "SensorSet | str",
    kind: str = "rf",
    config: ForestConfig | LSTMConfig | None = None,
    jobs: int = 1,
    validate: bool = True,
    log=lambda line: None,
) -> GraspModel:
    """Fit one model on `data`'s training split; score it on `val` when there is one.

    `jobs` is how many cores the fit may use (-1: all): the forest's n_jobs, the LSTM's
    torch threads.
    """
    sensors = sensor_set(sensors)
    cfg = config or default_config(kind)
    if isinstance(cfg, ForestConfig) != (kind == "rf"):
        raise AnalysisError(f"a {type(cfg).__name__} does not configure a {kind!r} model")
    periodic, other = columns(data.features, sensors)
    inputs = periodic + other
    scaler = MinMax.from_manifest(data.normalisation, inputs)
    # in an order that the same recorded bytes give again, however the sessions are named
    train = data.split("train").in_content_order()
    Xn = scaler.apply(data.take(train, inputs))
    start = time.perf_counter()
    history = None
    if isinstance(cfg, ForestConfig):  # the same as kind == "rf", checked above
        p = len(periodic)
        estimator = fit_forest(Xn[:, :p], Xn[:, p:], train.y, train.groups, cfg, jobs)
        model_features = fft_names(periodic, other, cfg.window, cfg.others)
    else:
        val = None
        if validate and "val" in data.splits:
            v = data.split("val")
            val = (scaler.apply(data.take("val", inputs)), v.y, v.groups)
        threads = (os.cpu_count() or 1) if jobs < 0 else max(1, jobs)
        estimator, history = fit_lstm(
            Xn, train.y, train.groups, len(data.classes), cfg, val, threads, log
        )
        model_features = inputs
    fit_s = time.perf_counter() - start
    if isinstance(cfg, ForestConfig):
        rows = len(strided_rows(train.groups, cfg.stride))
    else:
        rows = -(-len(train) // cfg.subsample)  # per epoch
    model = GraspModel(kind, sensors, periodic, other, scaler, cfg, data.classes, estimator)
    model.meta = {
        "format": FORMAT,
        "kind": kind,
        "sensors": sensors.key,
        "sensor_label": sensors.label,
        "periodic": periodic,
        "other": other,
        "inputs": [_signature(next(f for f in data.features if f["name"] == n)) for n in inputs],
        "model_features": model_features,
        "normalisation": scaler.as_dict(),
        "config": cfg.as_dict(),
        "classes": list(data.classes),
        "dataset": _dataset_identity(data, inputs),
        "training": {
            "trials": len(train.trial_ids),
            "rows": int(len(train)),
            "rows_fitted": int(rows),
            "fit_seconds": round(fit_s, 3),
            "jobs": jobs,
            "history": history,
        },
        "versions": versions(kind),
    }
    if any(n.startswith("camera_pca_") for n in inputs):  # online, frames become PCs here
        model.meta["camera_pca"] = data.pca
    log(f"fitted {kind} on {sensors.key}: {rows} rows in {fit_s:.1f} s")
    if validate and "val" in data.splits:
        model.validation = evaluate(model, data, "val", jobs)
        model.meta["training"]["val"] = model.validation.summary()
    return model


@dataclass
class Evaluation:
    """A model's predictions on one split and what they score."""

    split: str
    y_true: np.ndarray
    y_pred: np.ndarray
    groups: np.ndarray
    trial_ids: list[str]
    t_s: np.ndarray
    metrics: dict
    events: dict
    trial_names: dict[str, str] = field(default_factory=dict)  # trial id -> session/trial-NNNN

    def name(self, i: int) -> str:
        """Trial `i` as a person names it: its session and number."""
        return self.trial_names.get(self.trial_ids[i], self.trial_ids[i])

    def summary(self) -> dict:
        """The numbers, without the per-sample arrays (JSON-ready)."""
        return {
            "split": self.split,
            "trials": len(self.trial_ids),
            "metrics": self.metrics,
            "events": {k: v for k, v in self.events.items() if k != "trials"},
        }


def evaluate(
    model: GraspModel,
    data: Data,
    split: str,
    jobs: int = 1,
    events: EventConfig | None = None,
    filter_window: int | None = None,
) -> Evaluation:
    """Predict every sample of `split` and score it: per-class metrics and event counts."""
    groups = data.split(split).groups
    y_pred = model.predict(data.take(split, model.inputs), groups, jobs, filter_window)
    return evaluation_from(data, split, y_pred, events)


def _signature(f: dict) -> dict:
    return {k: f.get(k) for k in ("name", "unit", "source", "field", "index", "description")}


def _dataset_identity(data: Data, inputs: list[str]) -> dict:
    info = dict(data.info)
    uses_camera = any(n.startswith("camera_") for n in inputs)
    info["camera"] = info.get("camera") if uses_camera else None
    if not any(n.startswith("camera_pca_") for n in inputs):
        info["pca_sha256"] = None
    info["normalisation_sha256"] = digest(data.normalisation)
    return info


def versions(kind: str) -> dict:
    out: dict[str, str | None] = {"python": platform.python_version()}
    packages = ["rig-suite", "numpy", "scikit-learn", "skops"]
    if kind == "lstm":
        packages.append("torch")
    for name in packages:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def evaluation_from(
    data: Data, split: str, y_pred: np.ndarray, events: dict | EventConfig | None = None
) -> Evaluation:
    """An `Evaluation` of predictions made elsewhere (a worker) on `split`."""
    s = data.split(split)
    names = data.info.get("trial_names", {})
    return score(split, s.y, s.groups, s.trial_ids, s.t_s, data.classes, y_pred, events, names)


def score(
    split: str,
    y_true: np.ndarray,
    groups: np.ndarray,
    trial_ids: list[str],
    t_s: np.ndarray,
    classes: list[str],
    y_pred: np.ndarray,
    events: dict | EventConfig | None = None,
    trial_names: dict[str, str] | None = None,
) -> Evaluation:
    """Score predictions of one split's rows: per-class metrics and the event counts.

    `trial_names` (trial id → session/trial-NNNN) name the trials in figures.
    """
    if isinstance(events, dict):
        events = EventConfig(**events)
    y_pred = np.asarray(y_pred, dtype=np.int64)
    names = np.asarray(trial_ids, dtype=object)[groups]
    return Evaluation(
        split,
        y_true,
        y_pred,
        groups,
        trial_ids,
        t_s,
        classification(y_true, y_pred, classes),
        count_events(y_true, y_pred, names, classes, events),
        dict(trial_names or {}),
    )
