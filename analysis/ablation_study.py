"""The paper's ablation: one model per single sensor, per-class F1 on the validation split.

With `folds` > 1 each sensor is instead cross-validated over the training and validation
trials together (split by trial, stratified by outcome, normalisation refit per fold),
and the table gives the mean F1 over folds.
"""

import time
from typing import Any

import numpy as np

from analysis.data import Data
from analysis.parallel import Task, fold_data, run_tasks, timing
from analysis.sensors import SINGLE_SENSORS, SensorSet
from analysis.sweep import prepare, scratch


def ablation(
    data: Data,
    configs: dict,
    sensors: tuple[SensorSet, ...] = SINGLE_SENSORS,
    split: str = "val",
    folds: int = 0,
    seed: int = 0,
    jobs: int = 1,
    log=lambda line: None,
    scheduler: str | None = None,
) -> dict:
    """Per-class precision, recall and F1 of each (sensor, model) in `configs` ({kind: config}).

    `jobs` local processes (-1: every core) or, with `scheduler`, a Dask cluster's workers.
    Each fold's inputs are prepared once and shared by every sensor and model.
    """
    start = time.perf_counter()
    present = [s for s in sensors if _has(data, s)]
    tasks = []
    for s in present:
        for kind, config in configs.items():
            if folds > 1:
                tasks += [Task(s.key, kind, config, ("val",), fold) for fold in range(folds)]
            else:
                data.split(split)
                tasks.append(Task(s.key, kind, config, (split,), keep_predictions=True))
    pool = tuple(p for p in ("train", "val") if p in data.splits)
    with scratch() as folder:
        if folds > 1:
            folded = [fold_data(data, pool, folds, k, seed) for k in range(folds)]
            inputs = [prepare(d, configs, ("val",), folder, f"f{k}") for k, d in enumerate(folded)]
        else:
            inputs = [prepare(data, configs, (split,), folder)]
        runs = run_tasks(tasks, lambda task: inputs[task.fold], jobs, None, log, scheduler)
    results: dict = {}
    predictions: dict = {}
    for s in present:
        results[s.key], predictions[s.key] = {}, {}
        for kind in configs:
            mine = [r for r in runs if r["sensors"] == s.key and r["kind"] == kind]
            scored = [r["splits"]["val" if folds > 1 else split]["metrics"] for r in mine]
            results[s.key][kind] = _mean(scored, data.classes)
            results[s.key][kind]["confusion"] = np.sum(
                [m["confusion"] for m in scored], axis=0
            ).tolist()
            results[s.key][kind]["fit_seconds"] = sum(r["fit_seconds"] for r in mine)
            if folds <= 1:
                predictions[s.key][kind] = mine[0]["predictions"][split]
    return {
        "split": "cross-validation" if folds > 1 else split,
        "folds": folds,
        "models": list(configs),
        "configs": {k: c.as_dict() for k, c in configs.items()},
        "sensors": [s.key for s in present],
        "missing_sensors": [s.key for s in sensors if s not in present],
        "classes": data.classes,
        "dataset": data.info,
        "results": results,
        "predictions": predictions,
        "timing": timing(start, jobs, scheduler),
    }


def _has(data: Data, s: SensorSet) -> bool:
    from analysis.errors import UnknownSensorError
    from analysis.sensors import columns

    try:
        columns(data.features, s)
    except UnknownSensorError:
        return False
    return True


def _mean(scored: list[dict], classes: list[str]) -> dict:
    out: dict[str, Any] = {"per_class": {}}
    for c in classes:
        entry: dict[str, float | None] = {}
        for key in ("precision", "recall", "f1"):
            # folds where the class is absent have no score: the mean is over the others
            values = np.array(
                [m["per_class"][c][key] for m in scored if m["per_class"][c][key] is not None]
            )
            entry[key] = float(values.mean()) if len(values) else None
            if len(values) > 1:
                entry[f"{key}_std"] = float(values.std(ddof=1))
        out["per_class"][c] = entry
    macro = [m["macro_f1"] for m in scored if m["macro_f1"] is not None]
    out["macro_f1"] = float(np.mean(macro)) if macro else None
    return out
