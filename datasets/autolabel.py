"""The automatic labeller: events from the load cell, `/events`, IR and tactile.

It never reads `/sim/truth` (that is only for scoring). The method, in the order it runs;
every threshold is a field of `AutoLabelConfig` (CLI flags or a TOML/JSON file):

1. **Span.** Events are looked for from `pull_started` (else the first board sample)
   to `gripper_opened` (else the end of the file): before the pull nothing pulls on the
   fruit, and after the gripper opens a falling fruit is not a failed grasp.
2. **Separation** (the string let go while the fruit is held): the first
   `release_fired` in the span, unless the fruit had already fallen out. Its time is
   the first load-cell sample after the event at which the force has fallen by
   `release_drop_fraction` (0.5) of its value at the event, searched for
   `release_window_s` (0.3 s); with no such drop (a slack string), the event itself.
   A person may press release just as a sliding fruit leaves the fingers (the two have
   been seen within 10 ms of each other), and the load cell cannot tell that drop from a
   separation. The IR can: a fruit still held stays where the release left it, while
   one that left goes on moving away from the palm. So where the failure below is not
   earlier than the release, and the IR over `held_window_s` from `held_window_s` after
   the drop reads less than `gone_ir_fraction` (0.8) of its level in the
   `before_drop_samples` (8) samples before it, the drop is the failure, unless the
   tactile FSR, where it read more than twice `tactile_empty_counts` in those samples,
   still reads `held_fraction` (0.6) of that level: a fruit that slid fast just before
   the release and stayed still presses on it.
3. **Failure** (the fruit left the fingers): the load cell must first have carried
   `carry_force_n` (0.5 N); the failure is the first later sample below `empty_force_n`
   (0.25 N) that stays below it for `empty_hold_s` (0.2 s) or to the end — the fingers
   carry nothing any more. The gripper rings as the fruit lets go and the load cell
   feels its inertia either way, so "below" is judged on the force's running median
   over `ring_samples` (15) samples, and the failure is the first raw sample below
   empty within that median's half-window. A drop that follows a release within
   `release_window_s` is the separation, not a failure. Where the load cell never
   carried (the fingers never reached the fruit, and the arm moved off without it), a
   fallback: the IR's reading above `ir_floor_counts` below `ir_empty_fraction` (0.5)
   of what it was before the pull, and tactile below `tactile_empty_counts` (20), for
   `empty_hold_s`: the fruit has left the IR's view and presses on nothing. Above the
   floor, because the IR never reads zero without a fruit (below); half, because in
   daylight that floor is up to half a fruit's reading. The failure is where the IR
   began to fall: the sample after the last one within `onset_margin_counts` of its
   level before the pull. With no
   `release_fired` at all (a plant: the pedicel breaks, nobody releases) a drop after
   which the tactile FSR (or, if it read nothing at the start, the IR) keeps
   `held_fraction` (0.6) of its level in the `held_window_s` (0.2 s) before the pull is
   a separation: the fruit stayed. The level before the pull, not the one just before
   the drop: a fruit sliding out has already taken most of the tactile reading with it,
   and the IR never reads zero without a fruit (ambient light and the cover's own
   reflection leave 20–100 counts, the most in daylight), so a fraction of what is left
   proves nothing.
4. **Slip** (the fruit's skin sliding on the pads; the simulator's truth calls it slip
   above 0.5 mm/s): the fruit moves away from the palm, so the IR reflectance falls,
   and falls fast *for its level* (the IR falls about as 1/d² with the fruit's
   distance d, so a relative rate is a speed over a distance). The pads' own shear as
   the load rises moves the fruit too, as far per newton as the pads are soft, so how
   fast the IR may fall without a slip grows with how fast the load rises: a slow
   slide under a steady load and the pads' give under a load rising at 3–4 N/s move
   the IR alike, and only the load cell tells them apart. A sample is slipping where
   the least-squares slope over `slope_samples` (15) centred samples of IR, divided by
   the IR's level above `ir_floor_counts` (20), falls faster than `ir_slip_rate` (0.2
   per second) plus `ir_shear_per_newton` (0.15) for each N/s the load cell's force
   rises over the same window, or that of tactile (by its level above
   `tactile_floor_counts`, 5) faster than `tactile_slip_rate` (2.5 per second), while
   the load cell carries at least `slip_min_force_n` (0.3 N). Runs closer than
   `merge_gap_s` (0.05 s) merge; runs shorter than `min_slip_s` (0.03 s), or over
   which IR and tactile together fell less than `min_drop_counts` (8), are noise and
   dropped. Slips end at the failure or the separation at the latest. The slope window
   smears a run's start by half a window, so each start is moved to the first sample
   at which IR or tactile has left its level before the run (the median of the
   `slope_samples` before it) by `onset_margin_counts` (3 counts, about four times the
   ADC noise), never back into the slip before.

On simulated sessions `rig label --score` compares the result with `/sim/truth`.
"""

import json
import tomllib
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from datasets.align import hold
from datasets.errors import DatasetError
from datasets.labels import AUTO, TrialLabels
from datasets.trialdata import TrialData

# v3: a plant separation judged against the level before the pull; v4: a release as the
# fruit slid out is a failure; v5: the IR's slip rate allows for the pads' shear under a
# rising load; v6: a fruit the fingers never held is a failure once the IR's reading
# above its floor has halved (v5 waited for a tenth of the whole reading, below the
# ambient light's floor, and called such a trial no slip throughout); v7: a release
# after a fast slide is not a failure while the tactile FSR still reads the fruit
METHOD = "force-events-ir-v7"


@dataclass(frozen=True)
class AutoLabelConfig:
    """Thresholds of the automatic labeller; see the module docstring for each."""

    release_drop_fraction: float = 0.5
    release_window_s: float = 0.3
    carry_force_n: float = 0.5
    empty_force_n: float = 0.25
    empty_hold_s: float = 0.2
    ring_samples: int = 15
    held_fraction: float = 0.6
    held_window_s: float = 0.2
    gone_ir_fraction: float = 0.8
    before_drop_samples: int = 8
    ir_empty_fraction: float = 0.5
    tactile_empty_counts: float = 20.0
    slope_samples: int = 15
    ir_slip_rate: float = 0.2
    ir_shear_per_newton: float = 0.15
    tactile_slip_rate: float = 2.5
    ir_floor_counts: float = 20.0
    tactile_floor_counts: float = 5.0
    slip_min_force_n: float = 0.3
    merge_gap_s: float = 0.05
    min_slip_s: float = 0.03
    min_drop_counts: float = 8.0
    onset_margin_counts: float = 3.0

    def __post_init__(self) -> None:
        if self.slope_samples < 3:
            raise DatasetError("slope_samples must be at least 3")
        for f in fields(self):
            if getattr(self, f.name) < 0:
                raise DatasetError(f"labeller threshold {f.name} must not be negative")

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_file(cls, path: Path) -> "AutoLabelConfig":
        """Thresholds from a TOML or JSON file (a `[label]` table in TOML, or top level)."""
        path = Path(path)
        try:
            if path.suffix == ".json":
                data = json.loads(path.read_text())
            else:
                data = tomllib.loads(path.read_text())
        except (OSError, ValueError) as e:
            raise DatasetError(f"labeller config {path} cannot be read: {e}") from e
        data = data.get("label", data)
        return cls().updated(data, where=str(path))

    def updated(self, values: dict, where: str = "options") -> "AutoLabelConfig":
        known = {f.name: f.type for f in fields(self)}
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise DatasetError(
                f"unknown labeller setting(s) in {where}: {', '.join(unknown)}; "
                f"known: {', '.join(known)}"
            )
        cast: dict[str, Any] = {
            k: (int(v) if known[k] in (int, "int") else float(v)) for k, v in values.items()
        }
        return replace(self, **cast)


def propose(
    trial: TrialData,
    file_sha256: str,
    config: AutoLabelConfig | None = None,
    number: int | None = None,
) -> TrialLabels:
    """Propose the labels of one trial from its load cell, events, IR and tactile.

    `number` is the trial's number (from its file name); by default its metadata's.
    """
    cfg = config or AutoLabelConfig()
    t = trial.board_t
    if len(t) < cfg.slope_samples or len(trial.loadcell_t) == 0:
        raise DatasetError(f"{trial.path.name}: too few board or load-cell samples to label")
    force = hold(trial.loadcell_t, trial.force_n, t)
    span_start = _first(trial.event_times("pull_started"), int(t[0]))
    span_end = _first(trial.event_times("gripper_opened"), int(t[-1]) + 1)
    ir = trial.board["ir"].astype(float) if "ir" in trial.board else None
    tactile = trial.board["tactile"].astype(float) if "tactile" in trial.board else None

    failure = _failure(t, force, span_start, span_end, ir, tactile, cfg)
    separation = _separation(trial, force, span_start, span_end, failure, cfg)
    if separation is not None and failure is not None:
        if _moved_away(t, separation, ir, tactile, cfg):
            separation = None  # released as the fruit slid out: the drop was the failure
        else:
            failure = None  # the drop after the release was the separation
    elif (
        failure is not None
        and not trial.event_times("release_fired")
        and _still_held(t, failure, span_start, ir, tactile, cfg)
    ):
        separation, failure = failure, None  # a plant let go: the fruit stayed
    end = separation if separation is not None else failure
    slips = _slips(t, force, ir, tactile, span_start, end if end is not None else span_end, cfg)
    return TrialLabels(
        trial=trial.trial_index if number is None else number,
        file=trial.path.name,
        file_sha256=file_sha256,
        slips=slips,
        separation_ns=separation,
        failure_ns=failure,
        source=AUTO,
        labeller=AUTO,
        method={"name": METHOD, "params": cfg.as_dict()},
        trial_start_ns=trial.start_ns,
    )


def _still_held(t, drop_ns: int, pull_ns: int, ir, tactile, cfg) -> bool:
    """Whether the fruit stayed in the fingers when the load cell fell to empty.

    With no release on `/events` (a plant, whose pedicel broke) a drop is a separation
    if the tactile FSR (or, when it read nothing before the pull, the IR) keeps at least
    `held_fraction` of its level in the `held_window_s` before the pull over the same
    time after the drop; a fruit that left the fingers takes both with it."""
    if ir is None or tactile is None:
        return False
    after = _after_drop(t, drop_ns, cfg)
    if after is None:
        return False
    i_pull = int(np.searchsorted(t, pull_ns, side="left"))
    before = slice(max(0, i_pull - (after.stop - after.start)), max(1, i_pull))
    for x, floor in ((tactile, cfg.tactile_empty_counts), (ir, cfg.ir_floor_counts)):
        level = float(np.median(x[before]))
        if level > 2 * floor:
            return float(np.median(x[after])) >= cfg.held_fraction * level
    return False


def _after_drop(t, drop_ns: int, cfg) -> slice | None:
    """The samples over `held_window_s` from `held_window_s` after a drop (past its own
    ringing), or None where the trial ends before them."""
    i = int(np.searchsorted(t, drop_ns, side="left"))
    n = max(1, int(round(cfg.held_window_s * _rate(t))))
    return slice(i + n, i + 2 * n) if i + 2 * n <= len(t) else None


def _moved_away(t, drop_ns: int, ir, tactile, cfg) -> bool:
    """Whether the IR says the fruit went on moving away from the palm after a drop,
    and the tactile FSR does not say that it still presses on the finger.

    A fruit the fingers still hold stays about where it was, or the pads relax it back;
    one that left them is gone within tens of milliseconds. In 70 released trials of the
    realistic world (seven 20-trial `mixed` sessions) the picks read 0.91 of the level
    or more, the two fruits that left as the release came 0.57 and 0.64. But a fruit
    that slid fast in the last tens of milliseconds before the release has its IR level
    "before" from where it sat before the slide, and stays where the slide left it: the
    tactile FSR, which a fruit that left takes with it, then still reads `held_fraction`
    of its level before the drop (a pick of seed 7003, trial 30: IR 165 to 110 counts,
    tactile 672 to 671)."""
    after = _after_drop(t, drop_ns, cfg)
    i = int(np.searchsorted(t, drop_ns, side="left"))
    if ir is None or after is None or i < 1:
        return False
    before = slice(max(0, i - cfg.before_drop_samples), i)
    if tactile is not None:
        pressed = float(np.median(tactile[before]))
        if pressed > 2 * cfg.tactile_empty_counts and (
            float(np.median(tactile[after])) >= cfg.held_fraction * pressed
        ):
            return False
    return float(np.median(ir[after])) < cfg.gone_ir_fraction * float(np.median(ir[before]))


def _first(times: list[int], default: int) -> int:
    return min(times) if times else default


def _separation(trial, force, span_start, span_end, failure, cfg) -> int | None:
    t = trial.board_t
    releases = [r for r in trial.event_times("release_fired") if span_start <= r < span_end]
    if not releases:
        return None
    r = min(releases)
    window_ns = int(cfg.release_window_s * 1e9)
    if failure is not None and failure < r:
        return None  # the fruit had already left the fingers
    i0 = int(np.searchsorted(t, r, side="left"))
    if i0 >= len(t):
        return None
    at_release = force[i0]
    level = (1.0 - cfg.release_drop_fraction) * at_release
    stop = int(np.searchsorted(t, r + window_ns, side="right"))
    if at_release > cfg.empty_force_n:
        dropped = np.flatnonzero(force[i0:stop] < level)
        if len(dropped):
            return int(t[i0 + dropped[0]])
    return int(t[i0])


def _failure(t, force, span_start, span_end, ir, tactile, cfg) -> int | None:
    i_start = int(np.searchsorted(t, span_start, side="left"))
    i_end = int(np.searchsorted(t, span_end, side="left"))
    hold_n = max(1, int(round(cfg.empty_hold_s * _rate(t))))
    carried = np.flatnonzero(force[i_start:i_end] >= cfg.carry_force_n)
    if len(carried):
        first = i_start + int(carried[0])
        # the gripper rings when the fruit lets go and the load cell feels its inertia
        # swing either way: what counts as empty is the force's running median
        settled = _running_median(force[first:i_end], cfg.ring_samples) < cfg.empty_force_n
        i = _first_run(settled, hold_n)
        if i is None:
            return None
        # the drop itself: the first sample below empty in the median's half-window
        back = max(0, i - cfg.ring_samples // 2)
        below = np.flatnonzero(force[first + back : first + i + 1] < cfg.empty_force_n)
        return int(t[first + back + (int(below[0]) if len(below) else i - back)])
    if ir is None or tactile is None:
        return None
    before = ir[max(0, i_start - hold_n) : i_start + 1]
    ir_level = float(np.median(before)) if len(before) else float(ir[0])
    floor = cfg.ir_floor_counts
    gone = (ir[i_start:i_end] - floor < cfg.ir_empty_fraction * (ir_level - floor)) & (
        tactile[i_start:i_end] < cfg.tactile_empty_counts
    )
    i = _first_run(gone, hold_n)
    if i is None:
        return None
    # the fruit left when the IR began to fall from its level, not once it had halved
    still = np.flatnonzero(ir[i_start : i_start + i] >= ir_level - cfg.onset_margin_counts)
    return int(t[i_start + (int(still[-1]) + 1 if len(still) else i)])


def _running_median(x: np.ndarray, n: int) -> np.ndarray:
    """Centred running median over `n` samples (odd), the ends over what there is."""
    n |= 1
    if n <= 1 or len(x) < n:
        return x
    half = n // 2
    padded = np.concatenate([np.full(half, x[0]), x, np.full(half, x[-1])])
    return np.median(np.lib.stride_tricks.sliding_window_view(padded, n), axis=1)


def _first_run(mask: np.ndarray, n: int) -> int | None:
    """Index of the first run of True that lasts `n` samples or reaches the end."""
    if not mask.any():
        return None
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(np.int8), [0]))))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        if b - a >= n or b == len(mask):
            return int(a)
    return None


def _slope(x: np.ndarray, window: int, rate_hz: float) -> np.ndarray:
    """Centred least-squares slope per second; NaN where the window does not fit."""
    half = window // 2
    k = np.arange(-half, half + 1, dtype=float)
    kernel = k / np.sum(k * k) * rate_hz
    out = np.full(len(x), np.nan)
    if len(x) >= len(k):
        out[half : len(x) - half] = np.correlate(x, kernel, mode="valid")
    return out


def _rate(t: np.ndarray) -> float:
    return 1e9 / float(np.median(np.diff(t))) if len(t) > 1 else 150.0


def _slips(t, force, ir, tactile, span_start, end_ns, cfg) -> list[tuple[int, int]]:
    rate = _rate(t)
    window = cfg.slope_samples | 1
    moving = np.zeros(len(t), dtype=bool)
    signals = []
    # how fast the load rises (N/s): the pads' shear under it moves the fruit as well
    loading = np.maximum(np.nan_to_num(_slope(force, window, rate)), 0.0)
    for x, threshold, floor in (
        (ir, cfg.ir_slip_rate + cfg.ir_shear_per_newton * loading, cfg.ir_floor_counts),
        (tactile, cfg.tactile_slip_rate, cfg.tactile_floor_counts),
    ):
        if x is None:
            continue
        signals.append(x)
        level = np.maximum(x - floor, floor)
        with np.errstate(invalid="ignore"):
            moving |= _slope(x, window, rate) / level < -threshold
    moving &= force >= cfg.slip_min_force_n
    moving &= (t >= span_start) & (t < end_ns)
    runs = _runs(moving)
    merged: list[list[int]] = []
    gap = cfg.merge_gap_s * rate
    for a, b in runs:
        if merged and a - merged[-1][1] <= gap:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    out: list[tuple[int, int]] = []
    min_len = cfg.min_slip_s * rate
    for a, b in merged:
        if b - a < min_len:
            continue
        drop = sum(float(x[a] - x[b - 1]) for x in signals)
        if drop < cfg.min_drop_counts:
            continue
        start = int(t[_onset(signals, a, window, cfg.onset_margin_counts)])
        if out:  # the onset search never reaches back into the slip before
            start = max(start, out[-1][1])
        stop = int(t[b]) if b < len(t) else int(t[-1]) + 1
        stop = min(stop, end_ns)
        if stop > start:
            out.append((start, stop))
    return out


def _onset(signals: list[np.ndarray], a: int, window: int, margin: float) -> int:
    """First sample near `a` at which a signal has fallen `margin` below its level before."""
    half = window // 2
    lo = max(0, a - half)
    best = None
    for x in signals:
        before = x[max(0, lo - window) : lo]
        if len(before) == 0:
            continue
        level = float(np.median(before))
        below = np.flatnonzero(x[lo : a + window] < level - margin)
        if len(below):
            i = lo + int(below[0])
            best = i if best is None else min(best, i)
    return a if best is None else best


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(np.int8), [0]))))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]
