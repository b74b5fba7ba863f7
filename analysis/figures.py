"""PNG figures in the paper's style: confusion matrices and per-trial timelines.

Object-oriented matplotlib (`Figure` + the Agg canvas): no pyplot state, safe in workers.
"""

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from analysis.events import EVENT_LABELS, runs

NAMES = {
    "no_slip": "No Slip",
    "slip": "Slip",
    "failed_grasp": "Failed Grasp",
    "successful_pick": "Successful Pick",
}
SHADE = {
    "no_slip": None,
    "slip": "#ff9f9f",
    "failed_grasp": "#b7b7ff",
    "successful_pick": "#9fdf9f",
}
LINE = {"no_slip": "tab:blue", "slip": "tab:red", "failed_grasp": "tab:purple"}
LINE["successful_pick"] = "black"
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
    for ax, (title, cm) in zip(axes, cms, strict=False):
        cm = np.asarray(cm, dtype=float)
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
    """One trial, one panel per model: labels shaded, each class's prediction a line.

    Each panel dict: `title`, `t_s`, `y_true`, `y_pred`, `marks` [(event, sample)]. A
    high line means that class is predicted; lines are offset a little so none hides
    another. Separation (first labelled pick) is a dashed green line, failure a dashed
    purple one; each counted event is a triangle at the top, named in the legend.
    """
    fig = _figure((11, (2.3 if len(panels) <= 3 else 1.5) * len(panels) + 0.8))
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True))
    event_styles = dict(zip(EVENT_LABELS, "v^<>sDo", strict=True))
    seen_events = set()
    for ax, p in zip(axes, panels, strict=True):
        t = np.asarray(p["t_s"])
        y_true, y_pred = np.asarray(p["y_true"]), np.asarray(p["y_pred"])
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 1 / 150
        for code, name in enumerate(classes):
            if SHADE.get(name):
                for a, b in runs(y_true == code):
                    ax.axvspan(t[a], t[b - 1] + dt, color=SHADE[name], alpha=0.6, lw=0)
            level = (y_pred == code).astype(float) * (1 - 0.03 * code) + 0.015 * code
            ax.step(t, level, where="post", color=LINE.get(name), lw=1.2)
        for name, colour in (("successful_pick", "green"), ("failed_grasp", "tab:purple")):
            hits = np.flatnonzero(y_true == classes.index(name))
            if len(hits):
                ax.axvline(t[hits[0]], color=colour, ls="--", lw=1.2)
        for event, at in p.get("marks", []):
            ax.plot(t[min(at, len(t) - 1)], 1.12, event_styles[event], color="darkorange", ms=8)
            seen_events.add(event)
        ax.set_ylim(-0.1, 1.25)
        ax.set_yticks([0, 1], ["off", "on"])
        ax.set_title(p.get("title", ""), fontsize=9, loc="left")
    axes[-1].set_xlabel("time since the trial's start (s)")
    handles = [
        Line2D([], [], color=LINE.get(c), lw=1.5, label=f"predicted {NAMES.get(c, c)}")
        for c in classes
    ]
    handles += [
        Patch(color=SHADE[c], alpha=0.6, label=f"labelled {NAMES[c]}")
        for c in classes
        if SHADE.get(c)
    ]
    handles += [Line2D([], [], color="green", ls="--", label="separation")]
    handles += [Line2D([], [], color="tab:purple", ls="--", label="failure")]
    handles += [
        Line2D([], [], ls="", marker=event_styles[e], color="darkorange", label=EVENT_LABELS[e])
        for e in EVENT_LABELS
        if e in seen_events
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=5, fontsize=7, frameon=False)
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
                f"{f1[i, j]:.0%}",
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
