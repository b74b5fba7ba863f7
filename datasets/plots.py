"""One PNG per trial to check its labels at a glance.

Seven panels on one time axis (seconds since the trial's start): load-cell force,
tension, IR, tactile, IMU acceleration magnitude and z rate (one line per IMU: the
fingers' z rate is how fast they bend under the pull, which is much of what the IMU
tells a classifier) and the camera's fruit pixel count. The labelled states are shaded
behind every panel, labelled events are solid lines, `/events` (release, pull start and
end) dotted lines; on a simulated trial a strip on top shows the truth for comparison.
"""

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from datasets.align import hold
from datasets.camera_features import CameraConfig, FrameCache
from datasets.labels import CLASS_CODES, CLASS_COLOURS, TrialLabels
from datasets.trialdata import TrialData
from rig.samples import GRASP_STATES

COLOURS = CLASS_COLOURS  # shared with the analysis figures
_MARKED_EVENTS = ("pull_started", "release_fired", "pull_finished", "gripper_opened")
# the valve's and the release's shocks ring at hundreds of °/s for a few tenths of a
# second; the bending under the pull is a few °/s, against offsets of tens: so each line
# is drawn less its trial's median, on an axis that shows the bulk of the samples
GYRO_PANEL = "gyro z − median (°/s)"
_GYRO_BULK_PERCENT = (2.0, 98.0)
# the board's IMUs in the order its frames carry them (datasets never imports the board)
IMU_NAMES = ("IMU 0, left finger", "IMU 1, right finger", "IMU 2, body")


def plot_trial(
    trial: TrialData, labels: TrialLabels | None, out: Path, camera: CameraConfig | None = None
) -> Path:
    """Write the trial's label plot to `out` (PNG)."""
    fig = trial_figure(trial, labels, camera)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    return out


def trial_figure(
    trial: TrialData, labels: TrialLabels | None, camera: CameraConfig | None = None
) -> Figure:
    """The trial's label plot: the truth strip (simulated trials), then one axis a panel."""
    t = trial.board_t
    t0 = labels.trial_start_ns if labels is not None else trial.start_ns
    x = (t - t0) / 1e9
    panels: list[tuple[str, list[tuple[np.ndarray | None, str]]]] = [
        ("load cell (N)", [(hold(trial.loadcell_t, trial.force_n, t), "force")]),
        ("tension (counts)", [(trial.board.get("tension"), "tension")]),
        ("IR (counts)", [(trial.board.get("ir"), "IR")]),
        ("tactile (counts)", [(trial.board.get("tactile"), "tactile")]),
        ("|accel| (m/s²)", _imu_lines(trial)),
        (GYRO_PANEL, gyro_z_lines(trial)),
        ("fruit pixels", [(_pixels(trial, camera or CameraConfig()), "pixels")]),
    ]
    fig = Figure(figsize=(12, 12.5), layout="constrained")
    FigureCanvasAgg(fig)
    has_truth = trial.truth_state is not None
    heights = ([0.25] if has_truth else []) + [1.0] * len(panels)
    axes = fig.subplots(len(heights), 1, sharex=True, height_ratios=heights)
    if has_truth:
        _shade(axes[0], x, _truth_codes(trial))
        axes[0].set_yticks([])
        axes[0].set_ylabel("truth", rotation=0, ha="right", va="center")
        axes = axes[1:]
    codes = labels.classes(t) if labels is not None else None
    for ax, (title, lines) in zip(axes, panels, strict=True):
        if codes is not None:
            _shade(ax, x, codes)
        for values, name in lines:
            if values is not None:
                ax.plot(x, values, lw=0.8, label=name)
        ax.set_ylabel(title)
        if title == GYRO_PANEL:
            bulk = bulk_limits([v for v, _ in lines if v is not None])
            if bulk is not None:
                ax.set_ylim(*bulk)
        if len(lines) > 1:
            ax.legend(loc="upper right", fontsize=7)
        for e in trial.events:
            if e.kind in _MARKED_EVENTS:
                ax.axvline((e.t_ns - t0) / 1e9, color="0.4", ls=":", lw=0.8)
        if labels is not None:
            for when in _label_events(labels):
                ax.axvline((when - t0) / 1e9, color="k", lw=0.9)
    axes[-1].set_xlabel("time since the trial started (s)")
    axes[0].set_xlim(x[0], x[-1])
    for e in trial.events:
        if e.kind in _MARKED_EVENTS:
            axes[0].annotate(
                e.kind,
                ((e.t_ns - t0) / 1e9, 1.0),
                xycoords=("data", "axes fraction"),
                fontsize=7,
                rotation=90,
                va="top",
                ha="right",
                color="0.3",
            )
    fig.suptitle(_title(trial, labels))
    fig.legend(
        handles=[Patch(facecolor=COLOURS[s], edgecolor="0.6", label=s) for s in GRASP_STATES],
        loc="outside lower center",
        ncols=4,
        fontsize=8,
    )
    return fig


def _imu_lines(trial: TrialData):
    accel = trial.board.get("accel")
    if accel is None or accel.ndim != 3:
        return [(None, "accel")]
    mags = np.linalg.norm(accel, axis=2)
    return [(mags[:, i], name) for i, name in enumerate(IMU_NAMES[: mags.shape[1]])]


def gyro_z_lines(trial: TrialData) -> list[tuple[np.ndarray | None, str]]:
    """Each IMU's z rate (°/s) less its trial's median, with the IMU's name."""
    gyro = trial.board.get("gyro")
    if gyro is None or gyro.ndim != 3:
        return [(None, "gyro")]
    rates = np.degrees(gyro[:, :, 2])
    known = np.isfinite(rates)  # a sample without that IMU's reading holds NaN
    for i in range(rates.shape[1]):
        if known[:, i].any():
            rates[:, i] -= np.median(rates[known[:, i], i])
    return [(rates[:, i], name) for i, name in enumerate(IMU_NAMES[: rates.shape[1]])]


def bulk_limits(lines: list[np.ndarray]) -> tuple[float, float] | None:
    """Axis limits that show the samples' bulk, so that short shocks do not flatten
    the rest; None where no sample is known."""
    values = np.concatenate(lines) if lines else np.empty(0)
    values = values[np.isfinite(values)]
    if not len(values):
        return None
    low, high = np.percentile(values, _GYRO_BULK_PERCENT)
    pad = max(0.5 * (high - low), 0.5)
    return float(low - pad), float(high + pad)


def _pixels(trial: TrialData, camera: CameraConfig):
    if not trial.jpegs:
        return None
    frames = FrameCache(camera).trial(trial.jpegs)
    per_frame = frames.segment[frames.frame_row, 2]
    return hold(trial.camera_t, per_frame, trial.board_t)


def _truth_codes(trial: TrialData) -> np.ndarray:
    states = hold(*trial.truth_states(), trial.board_t)
    return np.array([CLASS_CODES[s] for s in states])


def _shade(ax, x: np.ndarray, codes: np.ndarray) -> None:
    edges = np.flatnonzero(np.diff(codes)) + 1
    starts = np.concatenate(([0], edges))
    stops = np.concatenate((edges, [len(codes) - 1]))
    for a, b in zip(starts, stops, strict=True):
        state = GRASP_STATES[int(codes[a])]
        alpha = 0.15 if state == "no_slip" else 0.5  # the common state, a light tint
        ax.axvspan(x[a], x[b], color=COLOURS[state], alpha=alpha, lw=0)


def _label_events(labels: TrialLabels) -> list[int]:
    out = [t for a, b in labels.slips for t in (a, b)]
    return out + [t for t in (labels.separation_ns, labels.failure_ns) if t is not None]


def _title(trial: TrialData, labels: TrialLabels | None) -> str:
    head = f"{trial.path.parent.name}/{trial.path.name}"
    if labels is None:
        return f"{head}: no labels"
    who = labels.labeller if labels.source == "reviewed" else "automatic"
    slips = f", {len(labels.slips)} slip(s)" if labels.slips else ""
    return f"{head}: {labels.outcome}{slips} — {who} labels, revision {labels.revision}"
