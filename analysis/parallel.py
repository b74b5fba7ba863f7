"""Fit-and-score tasks run with joblib, so a sweep uses every core.

A task is a plain function of arrays that returns plain numbers: it writes nothing and
shares nothing, so joblib can run it in local processes (the default, `loky`) or, under
`joblib.parallel_config(backend=...)`, on whatever backend the caller configures.
Each task is seeded by its settings, so results do not depend on where or in what
order tasks run.
"""

import time
from dataclasses import dataclass

import numpy as np
from joblib import Parallel, cpu_count, delayed

from analysis.data import Data, Split
from analysis.events import EventConfig
from analysis.scaling import MinMax


@dataclass(frozen=True)
class Task:
    """Fit `kind` on `sensors` with `config`, score it on `splits`."""

    sensors: str
    kind: str
    config: object
    splits: tuple[str, ...]
    fold: int = 0
    keep_predictions: bool = False


def workers(jobs: int) -> int:
    """`jobs` as joblib counts it: -1 is every core."""
    return cpu_count() if jobs is None or jobs < 0 else max(1, jobs)


def run_tasks(tasks: list[Task], data_of, jobs: int, events: EventConfig | None, log) -> list[dict]:
    """Run every task; `data_of(task)` gives the `Data` it trains and scores on.

    Tasks run `min(jobs, len(tasks))` at a time; each gets the rest of the cores for its
    own threads (forest trees, torch), so one task alone still uses them all.
    """
    total = workers(jobs)
    outer = max(1, min(total, len(tasks)))
    inner = max(1, total // outer)
    start = time.perf_counter()
    results = Parallel(n_jobs=outer)(delayed(run_task)(t, data_of(t), inner, events) for t in tasks)
    log(f"{len(tasks)} fits in {time.perf_counter() - start:.1f} s on {outer} worker(s)")
    return results


def run_task(task: Task, data: Data, jobs: int, events: EventConfig | None) -> dict:
    """Fit one model and score it; only numbers (and predictions if asked) come back."""
    from analysis.train import evaluate, fit

    model = fit(data, task.sensors, task.kind, task.config, jobs=jobs, validate=False)
    out = {
        "sensors": task.sensors,
        "kind": task.kind,
        "fold": task.fold,
        "fit_seconds": model.meta["training"]["fit_seconds"],
        "rows_fitted": model.meta["training"]["rows_fitted"],
        "history": model.meta["training"]["history"],
        "splits": {},
        "predictions": {},
    }
    for split in task.splits:
        if split not in data.splits:
            continue
        ev = evaluate(model, data, split, jobs, events)
        out["splits"][split] = ev.summary()
        if task.keep_predictions:
            out["predictions"][split] = ev.y_pred.astype(np.int8)
    return out


def fold_data(data: Data, pool: tuple[str, ...], folds: int, fold: int, seed: int) -> Data:
    """Fold `fold` of `folds`: the trials of `pool` split by trial, stratified by outcome.

    The held-out trials become `val`; the rest `train`, with the min–max normalisation
    refit on them (never on the held-out fold).
    """
    from sklearn.model_selection import StratifiedKFold

    parts = [data.split(s) for s in pool]
    X = np.concatenate([p.X for p in parts])
    y = np.concatenate([p.y for p in parts])
    t_s = np.concatenate([p.t_s for p in parts])
    offsets = np.cumsum([0] + [len(p.trial_ids) for p in parts])
    groups = np.concatenate([p.groups + o for p, o in zip(parts, offsets, strict=False)])
    ids = [t for p in parts for t in p.trial_ids]
    outcome = np.array([_outcome(y[groups == g], data.classes) for g in range(len(ids))])
    splitter = StratifiedKFold(n_splits=folds, shuffle=True, random_state=seed)
    train_trials, val_trials = list(splitter.split(np.zeros(len(ids)), outcome))[fold]

    def subset(trials) -> Split:
        keep = np.isin(groups, trials)
        g = np.searchsorted(np.sort(trials), groups[keep])
        return Split(X[keep], y[keep], g, [ids[i] for i in np.sort(trials)], t_s[keep])

    train, val = subset(train_trials), subset(val_trials)
    names = data.feature_names
    scaler = MinMax.fit(train.X, names)
    norm = {"fit_on": "train", **scaler.as_dict()}
    info = dict(data.info, fold=f"{fold + 1}/{folds}")
    return Data(data.features, norm, data.classes, {"train": train, "val": val}, info)


def _outcome(y: np.ndarray, classes: list[str]) -> int:
    for name in ("failed_grasp", "successful_pick"):
        if (y == classes.index(name)).any():
            return classes.index(name)
    return 0
