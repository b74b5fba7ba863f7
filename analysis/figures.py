"""PNG figures in the paper's style: confusion matrices and per-trial timelines.

Object-oriented matplotlib (`Figure` + the Agg canvas): no pyplot state, safe in workers.
"""

from pathlib import Path

import numpy as np
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from analysis.events import EVENT_LABELS, runs
from datasets.labels import CLASS_COLOURS

NAMES = {
    "no_slip": "No Slip",
    "slip": "Slip",
    "failed_grasp": "Failed Grasp",
    "successful_pick": "Successful Pick",
}
COLOURS = CLASS_COLOURS  # the same colour for a class as in `rig label plot`
DPI = 100


def _figure(size) -> Figure:
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def confusion_png(
    cms: list[tuple[str, list[list[int]]]], classes: list[str], path: Path, cols: int = 4
) -> Path:
    """One panel per (title, confusion matrix), `cols` a row: row-normalised colour, counts."""
    ncols = min(cols, len(cms))
    nrows = -(-len(cms) // ncols)
    fig = _figure((4.6 * ncols, 4.2 * nrows))
    axes = np.atleast_1d(fig.subplots(nrows, ncols)).ravel()
    for ax in axes[len(cms) :]:
        ax.set_axis_off()
    labels = [NAMES.get(c, c) for c in classes]
    for ax, (title, counts) in zip(axes, cms, strict=False):
        cm = np.asarray(counts, dtype=float)
        rows = cm.sum(axis=1, keepdims=True)
        frac = np.divide(cm, rows, out=np.zeros_like(cm), where=rows > 0)
        ax.imshow(frac, vmin=0, vmax=1, cmap="Blues")
        for i in range(len(classes)):
            for j in range(len(classes)):
                colour = "white" if frac[i, j] > 0.6 else "black"
                text = f"{frac[i, j]:.0%}\n{int(cm[i, j])}"
                ax.text(j, i, text, ha="center", va="center", fontsize=8, color=colour)
        ax.set_xticks(range(len(classes)), labels, rotation=30, ha="right", fontsize=8)
        ax.set_yticks(range(len(classes)), labels, fontsize=8)
        ax.set_xlabel("predicted")
        ax.set_ylabel("labelled")
        ax.set_title(title, fontsize=9)
    fig.savefig(path, dpi=DPI)
    return Path(path)


def timeline_png(panels: list[dict], classes: list[str], path: Path, title: str = "") -> Path:
    """One trial, one panel per model, one lane per class, as the paper's figures read.

    Each panel dict: `title`, `t_s`, `y_true`, `y_pred`, `marks` [(event, sample)]. In
    each class's lane the upper bar is where the model predicted that class and the
    lower, paler bar where it is labelled, so a prediction sits right over its label and
    a miss or a false call shows as a bar alone. Each counted event is a triangle above
    the lanes, named in the legend.
    """
    fig = _figure((11, (0.45 * len(classes) + 0.9) * len(panels) + 1.0))
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True))
    event_styles = dict(zip(EVENT_LABELS, "v^<>sDo", strict=True))
    seen_events = set()
    top = len(classes)
    for ax, p in zip(axes, panels, strict=True):
        t = np.asarray(p["t_s"])
        y_true, y_pred = np.asarray(p["y_true"]), np.asarray(p["y_pred"])
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 1 / 150
        for code, name in enumerate(classes):
            lane = top - 1 - code  # the first class on top
            colour = COLOURS.get(name, "0.5")
            for y, rows, alpha in ((lane + 0.5, y_pred, 1.0), (lane + 0.1, y_true, 0.4)):
                spans = [(t[a], t[b - 1] + dt - t[a]) for a, b in runs(rows == code)]
                ax.broken_barh(spans, (y, 0.38), color=colour, alpha=alpha, lw=0)
            if lane:
                ax.axhline(lane, color="0.85", lw=0.6)
        for event, at in p.get("marks", []):
            ax.plot(t[min(at, len(t) - 1)], top + 0.3, event_styles[event], color="black", ms=6)
            seen_events.add(event)
        ax.set_ylim(0, top + 0.6)
        ax.set_yticks(
            [top - 1 - i + 0.5 for i in range(top)], [NAMES.get(c, c) for c in classes], fontsize=8
        )
        ax.tick_params(axis="y", length=0)
        ax.set_title(p.get("title", ""), fontsize=9, loc="left")
    axes[-1].set_xlabel("time since the trial's start (s)")
    handles: list[Artist] = [
        Patch(color="0.3", label="upper bar: predicted"),
        Patch(color="0.3", alpha=0.4, label="lower bar: labelled"),
    ]
    handles += [Patch(color=COLOURS.get(c, "0.5"), label=NAMES.get(c, c)) for c in classes]
    handles += [
        Line2D([], [], ls="", marker=event_styles[e], color="black", label=EVENT_LABELS[e])
        for e in EVENT_LABELS
        if e in seen_events
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=6, fontsize=7, frameon=False)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=DPI)
    return Path(path)


def loss_png(history: list[dict], path: Path) -> Path:
    """Training (and validation) loss per epoch of an LSTM."""
    fig = _figure((5, 3.2))
    ax = fig.subplots()
    epochs = [h["epoch"] for h in history]
    ax.plot(epochs, [h["train_loss"] for h in history], label="training")
    if history and "val_loss" in history[0]:
        ax.plot(epochs, [h["val_loss"] for h in history], label="validation")
    ax.set_xlabel("epoch")
    ax.set_ylabel("cross-entropy")
    ax.legend(frameon=False)
    fig.savefig(path, dpi=DPI)
    return Path(path)


def f1_heatmap_png(rows: list[str], classes: list[str], f1: np.ndarray, path: Path, title: str):
    """Sensors × classes of F1, the ablation at a glance."""
    fig = _figure((1.4 * len(classes) + 2.5, 0.45 * len(rows) + 1.2))
    ax = fig.subplots()
    ax.imshow(f1, vmin=0, vmax=1, cmap="viridis", aspect="auto")
    for i in range(len(rows)):
        for j in range(len(classes)):
            ax.text(
                j,
                i,
                "absent" if np.isnan(f1[i, j]) else f"{f1[i, j]:.0%}",
                ha="center",
                va="center",
                fontsize=8,
                color="black" if f1[i, j] > 0.5 else "white",
            )
    ax.set_xticks(range(len(classes)), [NAMES.get(c, c) for c in classes], fontsize=8)
    ax.set_yticks(range(len(rows)), rows, fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.savefig(path, dpi=DPI)
    return Path(path)
