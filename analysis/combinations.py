"""The paper's sensor combinations: each fit on training, scored on test and plant trials.

For every combination (default: the paper's twelve) and model, per-class metrics on the
validation, test and (where the dataset has one) plant splits and the event counts of
each; the predictions are kept for the figures.
"""

import time
from typing import Any

from analysis.data import PLANT, Data
from analysis.events import EventConfig
from analysis.parallel import Task, run_tasks, timing
from analysis.sensors import PAPER_COMBINATIONS, SensorSet
from analysis.sweep import prepare, scratch

BEST = "imu+tension+tactile+camera_com"  # the paper's best combination


def combos(
    data: Data,
    configs: dict,
    combinations: tuple[SensorSet, ...] = PAPER_COMBINATIONS,
    events: EventConfig | None = None,
    jobs: int = 1,
    log=lambda line: None,
    scheduler: str | None = None,
) -> dict:
    """Fit every (combination, model) of `configs` ({kind: config}) and score it.

    `jobs` local processes (-1: every core) or, with `scheduler`, a Dask cluster's workers.
    """
    start = time.perf_counter()
    splits = tuple(s for s in ("val", "test", PLANT) if s in data.splits)
    data.split("test")
    tasks = [
        Task(c.key, kind, config, splits, keep_predictions=True)
        for c in combinations
        for kind, config in configs.items()
    ]
    with scratch() as folder:
        inputs = prepare(data, configs, splits, folder)
        runs = run_tasks(tasks, lambda task: inputs, jobs, events, log, scheduler)
    results: dict[str, dict[str, Any]] = {c.key: {} for c in combinations}
    predictions: dict[str, dict[str, Any]] = {c.key: {} for c in combinations}
    for r in runs:
        results[r["sensors"]][r["kind"]] = {
            "fit_seconds": r["fit_seconds"],
            "rows_fitted": r["rows_fitted"],
            "history": r["history"],
            "splits": r["splits"],
        }
        predictions[r["sensors"]][r["kind"]] = r["predictions"]
    return {
        "combinations": [c.key for c in combinations],
        "labels": {c.key: c.label for c in combinations},
        "models": list(configs),
        "configs": {k: c.as_dict() for k, c in configs.items()},
        "splits": list(splits),
        "classes": data.classes,
        "dataset": data.info,
        "events_config": (events or EventConfig()).as_dict(),
        "results": results,
        "predictions": predictions,
        "timing": timing(start, jobs, scheduler),
    }

