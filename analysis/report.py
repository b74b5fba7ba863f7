"""Markdown reports with PNG figures, their tables laid out as the paper's.

Each writer puts `report.md`, its PNGs and `results.json` (every number in the report)
in one folder. Timings are kept apart, in a last "Timing" section and under `timing`,
so the same seed gives the same report above that line.
"""

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from analysis import figures
from analysis.combinations import BEST
from analysis.events import EVENT_LABELS
from analysis.paper import WITHIN_POINTS
from analysis.sensors import BASELINE
from analysis.settings import TIMELINE_TRIALS

if TYPE_CHECKING:
    from analysis.train import Evaluation
from analysis.tables import (
    ABLATION_LABELS,
    MODEL_NAMES,
    ablation_beside_paper,
    ablation_table,
    combos_beside_paper,
    combos_table,
    events_table,
    f1_table,
    pct,
    scores_table,
)

TIMING = "## Timing"


def write_json(path: Path, data: dict) -> None:
    Path(path).write_text(json.dumps(_plain(data), indent=1, sort_keys=True) + "\n")


def _plain(x):
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items() if k != "predictions"}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if hasattr(x, "__dataclass_fields__"):
        return _plain(vars(x))
    return x


def _timing(lines: list[str], items: list[tuple[str, str]]) -> None:
    lines += ["", TIMING, "", *[f"- {k}: {v}" for k, v in items]]


def pick_trials(evaluations: list, n: int) -> list[int]:
    """Up to `n` trial indices worth plotting: those with events first, then one of each outcome."""
    first = evaluations[0].events["trials"]
    score = [
        sum(sum(ev.events["trials"][i].counts.values()) for ev in evaluations)
        for i in range(len(first))
    ]
    chosen = [i for i in sorted(range(len(first)), key=lambda i: (-score[i], i)) if score[i] > 0][
        :n
    ]
    for outcome in ("successful_pick", "failed_grasp", "held"):
        for i, t in enumerate(first):
            if len(chosen) >= n:
                break
            if t.outcome == outcome and i not in chosen:
                chosen.append(i)
                break
    return sorted(chosen[:n])


def trial_panel(ev, i: int, title: str) -> dict:
    rows = ev.groups == i
    return {
        "title": title,
        "t_s": ev.t_s[rows],
        "y_true": ev.y_true[rows],
        "y_pred": ev.y_pred[rows],
        "marks": ev.events["trials"][i].marks,
    }


def timelines(
    folder: Path, named: "list[tuple[str, Evaluation]]", classes, n: int, prefix: str
) -> list[str]:
    """One PNG per chosen trial, one panel per (name, evaluation); returns the file names."""
    out = []
    for i in pick_trials([ev for _, ev in named], n):
        ev0 = named[0][1]
        trial = ev0.name(i) if hasattr(ev0, "name") else ev0.trial_ids[i]
        te = ev0.events["trials"][i]
        panels = []
        for name, ev in named:
            counted = ", ".join(
                f"{EVENT_LABELS[k]} {v}" for k, v in ev.events["trials"][i].counts.items() if v
            )
            panels.append(trial_panel(ev, i, f"{name}: {counted or 'no events'}"))
        file = f"{prefix}-{trial.replace('/', '-')}.png"
        figures.timeline_png(panels, classes, folder / file, f"{trial} ({te.outcome})")
        out.append(file)
    return out


def write_model_report(model, folder: Path, n_trials: int = 4) -> Path:
    """The training report: settings, validation scores, events and figures, the loss."""
    folder = Path(folder)
    m = model.meta
    tr = m["training"]
    lines = [
        f"# {MODEL_NAMES[model.kind]} on {model.sensors.label}",
        "",
        f"- dataset: `{m['dataset']['name']}` "
        f"(manifest sha256 `{m['dataset']['manifest_sha256'][:12]}`)",
        f"- trained on {tr['trials']} trials, {tr['rows']} samples ({tr['rows_fitted']} fitted)",
        f"- inputs: {len(m['inputs'])} columns → {len(m['model_features'])} model features",
        f"- settings: {', '.join(f'{k} {v}' for k, v in m['config'].items())}",
        "",
    ]
    val = tr.get("val")
    if val:
        lines += [
            "## Validation",
            "",
            scores_table([(MODEL_NAMES[model.kind], val["metrics"])], model.classes),
            "",
            events_table([("Validation", val["events"])]),
            "",
        ]
        figures.confusion_png(
            [("validation", val["metrics"]["confusion"])],
            model.classes,
            folder / "confusion-val.png",
        )
        lines += ["![confusion matrix, validation](confusion-val.png)", ""]
    if model.validation is not None:
        named = [(MODEL_NAMES[model.kind], model.validation)]
        pngs = timelines(folder, named, model.classes, n_trials, "timeline-val")
        lines += ["## Validation trials", "", *[f"![{p}]({p})" for p in pngs], ""]
    if tr.get("history"):
        figures.loss_png(tr["history"], folder / "loss.png")
        lines += ["## Training loss", "", "![loss per epoch](loss.png)", ""]
    _timing(lines, [("fit", f"{tr['fit_seconds']} s with --jobs {tr['jobs']}")])
    (folder / "report.md").write_text("\n".join(lines) + "\n")
    return folder / "report.md"


def write_evaluation_report(
    model, ev, folder: Path, dataset_name: str, seconds: float, n_trials: int = TIMELINE_TRIALS
) -> Path:
    """`rig analyze evaluate`: scores, events, confusion matrix and timelines of one split."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    name = MODEL_NAMES[model.kind]
    figures.confusion_png(
        [(f"{name}, {ev.split}", ev.metrics["confusion"])],
        model.classes,
        folder / f"confusion-{ev.split}.png",
    )
    pngs = timelines(folder, [(name, ev)], model.classes, n_trials, f"timeline-{ev.split}")
    lines = [
        f"# {name} on {model.sensors.label}: `{dataset_name}` {ev.split} split",
        "",
        f"{len(ev.trial_ids)} trials, {len(ev.y_true)} samples; "
        f"majority filter window {model.config.filter} (0: none).",
        "",
        "## Per-class scores",
        "",
        scores_table([(name, ev.metrics)], model.classes),
        "",
        f"Macro F1 {pct(ev.metrics['macro_f1'])}, accuracy {pct(ev.metrics['accuracy'])}.",
        "",
        f"![confusion matrix](confusion-{ev.split}.png)",
        "",
        "## Events",
        "",
        events_table([(ev.split, ev.events)]),
        "",
        "Definitions and tolerances: `analysis/events.py`; here "
        + ", ".join(f"{k} {v}" for k, v in ev.events["config"].items())
        + ".",
        "",
        "## Trials",
        "",
        *[f"![{p}]({p})" for p in pngs],
    ]
    _timing(lines, [("predict and score", f"{seconds:.1f} s")])
    (folder / "report.md").write_text("\n".join(lines) + "\n")
    write_json(
        folder / "results.json",
        {"evaluation": ev.summary(), "model": model.meta, "timing": {"seconds": round(seconds, 2)}},
    )
    return folder / "report.md"


def write_ablation_report(result: dict, folder: Path, data=None, n_trials: int = 2) -> Path:
    """`rig analyze ablation`: the paper's F1 table, F1 and confusion figures, timelines.

    Timelines (one panel per sensor) need `data` and a single scored split (no folds).
    """
    from analysis.train import evaluation_from

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    models = " (".join(MODEL_NAMES[k] for k in result["models"]) + (
        ")" if len(result["models"]) > 1 else ""
    )
    where = (
        f"mean over {result['folds']} folds of the training and validation trials"
        if result["folds"] > 1
        else f"the {result['split']} split"
    )
    lines = [
        f"# Ablation: one model per sensor, `{result['dataset']['name']}`",
        "",
        f"F1 per state on {where}; {models}.",
        "",
        ablation_table(result),
        "",
    ]
    if result["missing_sensors"]:
        lines += [f"Not in this dataset: {', '.join(result['missing_sensors'])}.", ""]
    beside, _ = ablation_beside_paper(result)
    if beside:
        lines += [
            "## Beside the paper",
            "",
            "Each cell as `this (paper)`: the paper's F1 is its validation split's, on its "
            f"real rig (its table 3; it gives no other split); bold within ±{WITHIN_POINTS} "
            "points.",
            "",
            beside,
            "",
        ]
    for kind in result["models"]:
        f1 = np.array(
            [
                [result["results"][s][kind]["per_class"][c]["f1"] for c in result["classes"]]
                for s in result["sensors"]
            ],
            dtype=float,  # an absent class's None is NaN: a blank cell
        )
        file = f"ablation-{kind}.png"
        figures.f1_heatmap_png(
            [ABLATION_LABELS.get(s, s) for s in result["sensors"]],
            result["classes"],
            f1,
            folder / file,
            f"{MODEL_NAMES[kind]}: F1 per sensor",
        )
        lines += [f"![{MODEL_NAMES[kind]} F1 per sensor]({file})", ""]
        cms = [
            (ABLATION_LABELS.get(s, s), result["results"][s][kind]["confusion"])
            for s in result["sensors"]
        ]
        file = f"confusion-{kind}.png"
        figures.confusion_png(cms, result["classes"], folder / file, cols=4)
        lines += [f"![{MODEL_NAMES[kind]} confusion matrices per sensor]({file})", ""]
        preds = result.get("predictions", {})
        if data is not None and result["folds"] <= 1 and preds:
            split = result["split"]
            named = [
                (
                    f"{MODEL_NAMES[kind]}, {ABLATION_LABELS.get(s, s)}",
                    evaluation_from(data, split, preds[s][kind]),
                )
                for s in result["sensors"]
            ]
            pngs = timelines(folder, named, result["classes"], n_trials, f"timeline-{kind}")
            lines += [*[f"![{p}]({p})" for p in pngs], ""]
    lines += [
        "Settings: "
        + "; ".join(
            f"{k}: {', '.join(f'{a} {b}' for a, b in c.items())}"
            for k, c in result["configs"].items()
        )
    ]
    t = result["timing"]
    fits = ", ".join(
        f"{s}/{k} {result['results'][s][k]['fit_seconds']:.1f} s"
        for s in result["sensors"]
        for k in result["models"]
    )
    _timing(
        lines, [("whole ablation", f"{t['seconds']} s with --jobs {t['jobs']}"), ("fits", fits)]
    )
    (folder / "report.md").write_text("\n".join(lines) + "\n")
    write_json(folder / "results.json", result)
    return folder / "report.md"


def write_combos_report(result: dict, data, folder: Path, n_trials: int = TIMELINE_TRIALS) -> Path:
    """`rig analyze combos`: the event table, F1 per combination, the best one's figures."""
    from analysis.train import evaluation_from

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    classes = result["classes"]
    models = result["models"]
    cell = "RF (LSTM)" if len(models) > 1 else MODEL_NAMES[models[0]]
    lines = [
        f"# Sensor combinations, `{result['dataset']['name']}`",
        "",
        f"Each combination fit on the training split and scored on the others; cells are {cell}.",
        "",
        "## Events",
        "",
        combos_table(result),
        "",
        "Counts per split: slips per labelled slip interval, the rest per trial or per "
        "predicted episode, as defined in `analysis/events.py`: "
        + ", ".join(f"{k} {v}" for k, v in result["events_config"].items())
        + ".",
        "",
    ]
    beside = combos_beside_paper(result)
    if beside:
        lines += [
            "## Beside the paper",
            "",
            "Each of the paper's combinations' events beside its counts on its real rig "
            "(its results table), RF (LSTM) in both.",
            "",
            beside,
            "",
        ]
    for split in [s for s in ("test", "plant", "val") if s in result["splits"]]:
        lines += [f"## Per-class F1, {split} split", "", f1_table(result, split), ""]
    best = BEST if BEST in result["combinations"] else result["combinations"][-1]
    label = result["labels"][best]
    evals = {}
    for split in result["splits"]:
        for kind in models:
            pred = result["predictions"].get(best, {}).get(kind, {}).get(split)
            if pred is not None:
                evals[split, kind] = evaluation_from(data, split, pred, result["events_config"])
    for split, title in (("val", "Validation"), ("test", "Test")):
        blocks = [(MODEL_NAMES[k], evals[split, k].metrics) for k in models if (split, k) in evals]
        if not blocks:
            continue
        lines += [f"## {title} results, {label}", "", scores_table(blocks, classes), ""]
        file = f"confusion-{split}.png"
        cms = [
            (f"{MODEL_NAMES[k]}, {split}", evals[split, k].metrics["confusion"])
            for k in models
            if (split, k) in evals
        ]
        figures.confusion_png(cms, classes, folder / file)
        lines += [f"![confusion matrices, {split}]({file})", ""]
    base = BASELINE.key if BASELINE.key in result["combinations"] else None
    for split in [s for s in ("test", "plant") if s in result["splits"]]:
        named = []
        if base and base != best and "rf" in models:
            pred = result["predictions"][base]["rf"][split]
            named.append(
                (
                    f"Random Forest, {result['labels'][base]} (baseline)",
                    evaluation_from(data, split, pred, result["events_config"]),
                )
            )
        named += [
            (f"{MODEL_NAMES[k]}, {label}", evals[split, k]) for k in models if (split, k) in evals
        ]
        pngs = timelines(folder, named, classes, n_trials, f"timeline-{split}")
        lines += [f"## Trials, {split} split", "", *[f"![{p}]({p})" for p in pngs], ""]
    t = result["timing"]
    fits = [
        (f"fit {result['labels'][k]} {m}", f"{result['results'][k][m]['fit_seconds']:.1f} s")
        for k in result["combinations"]
        for m in models
    ]
    _timing(lines, [("whole sweep", f"{t['seconds']} s with --jobs {t['jobs']}"), *fits])
    (folder / "report.md").write_text("\n".join(lines) + "\n")
    write_json(folder / "results.json", result)
    return folder / "report.md"
