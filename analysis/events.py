"""The paper's event counts, with the tolerances and minimum durations it left informal.

Per trial, from the labelled class of each 150 Hz sample (`y_true`) and the model's
(`y_pred`, after any filter). All lengths are in seconds in `EventConfig` and become
whole samples at `rate_hz` (`round(seconds * rate_hz)`). Defaults: tolerance T = 0.2 s
(30 samples), merge gap G = 0.1 s (15), minimum duration D = 0.02 s (3), revert R = 0.1 s
(15). A sample range `[a, b)` is half open.

What is labelled (from `y_true`):

- *slip intervals*: each maximal run of samples labelled `slip`;
- *separation* `s`: the first sample labelled `successful_pick` (a successful pick);
- *failure* `f`: the first sample labelled `failed_grasp` (a failed grasp);
- the *attached phase* `[0, e)`: `e` is `s` or `f`, or the trial's length `n` if neither.

What is predicted: an *episode* of class c is a maximal run of samples predicted c,
after joining runs separated by fewer than G samples of other classes. As the paper
puts it, a state is *missed* when not one of its samples is predicted, so any episode
detects (even one sample long); a *false* detection must be an episode lasting at least
D samples, so that a blip of one or two samples is not an event. Two ranges *overlap*
when they share a sample.

The counts (each is a number of occurrences, summed over trials):

1. **missed slip** — per slip interval `[a, b)`: no slip episode overlaps
   `[a - T, b + T)`. T allows for the causal windows' delay and the subjective edges
   of a slip label.
2. **false slip** — per slip episode of at least D samples that overlaps no
   `[a - T, b + T)` of its trial (a slip predicted disconnected from every labelled slip).
3. **missed successful pick** — per trial with a separation: no successful-pick
   episode overlaps `[s - T, n)` (no pick prediction follows the separation).
4. **false successful pick** — per successful-pick episode of at least D samples that
   starts while the fruit is still attached, more than T before the grasp ends
   (`start < e - T`): a pick called early, whether it stays a pulse or runs on into the
   real separation (in which case the pick is not also missed). A pick first predicted
   after a failure is not one: a failure read as a pick is (5).
5. **missed failed grasp** — per trial with a failure: no failed-grasp episode overlaps
   `[f - T, n)` (the failure never recognised), or after the failure the prediction is
   `successful_pick` for R or more consecutive samples (the failure read as a pick, the
   paper's case, even where it was called a failure first).
6. **false failed grasp** — per failed-grasp episode of at least D samples that starts
   more than T before the failure (`start < f - T`), or any in a trial without a
   failure: a held fruit, or a pick, called a failure.
7. **unsustained successful pick** — per trial with a separation whose pick was not
   missed: after the start `p` of its first successful-pick episode overlapping
   `[s - T, n)`, the prediction leaves `successful_pick` for R or more consecutive
   samples (of any other classes). A pick that flickers — leaves it for fewer than R
   samples at a time — is sustained; one that reverts is not, even at the very end.
"""

from dataclasses import asdict, dataclass, field

import numpy as np

from analysis.errors import AnalysisError
from analysis.windows import trial_bounds

EVENTS = (
    "missed_slip",
    "false_slip",
    "missed_successful_pick",
    "false_successful_pick",
    "missed_failed_grasp",
    "false_failed_grasp",
    "unsustained_successful_pick",
)
EVENT_LABELS = {
    "missed_slip": "Missed Slips",
    "false_slip": "False Slips",
    "missed_successful_pick": "Missed Successful Pick",
    "false_successful_pick": "False Successful Pick",
    "missed_failed_grasp": "Missed Failed Grasp",
    "false_failed_grasp": "False Failed Grasp",
    "unsustained_successful_pick": "Unsustained Successful Pick",
}


@dataclass(frozen=True)
class EventConfig:
    """Tolerances and durations of the event definitions (module docstring), in seconds."""

    rate_hz: float = 150.0
    tolerance_s: float = 0.2
    merge_gap_s: float = 0.1
    min_duration_s: float = 0.02
    revert_s: float = 0.1

    def samples(self, seconds: float) -> int:
        return int(round(seconds * self.rate_hz))

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass
class TrialEvents:
    """One trial's counts and, for the figures, where each counted event is (sample)."""

    trial_id: str
    outcome: str
    counts: dict[str, int]
    marks: list[tuple[str, int]] = field(default_factory=list)
    slip_intervals: int = 0


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs `[start, end)` of True."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def episodes(mask: np.ndarray, gap: int, min_len: int = 1) -> list[tuple[int, int]]:
    """Runs of True joined over gaps shorter than `gap`, kept if at least `min_len` long."""
    merged: list[tuple[int, int]] = []
    for a, b in runs(mask):
        if merged and a - merged[-1][1] < gap:
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
    return [(a, b) for a, b in merged if b - a >= min_len]


def _overlaps(ep: tuple[int, int], a: int, b: int) -> bool:
    return ep[0] < b and a < ep[1]


def trial_events(
    y_true: np.ndarray,
    y_pred: np.ndarray,
    classes: list[str],
    config: EventConfig | None = None,
    trial_id: str = "",
) -> TrialEvents:
    """The event counts of one trial (see the module docstring for each definition)."""
    cfg = config or EventConfig()
    y_true, y_pred = np.asarray(y_true), np.asarray(y_pred)
    if y_true.shape != y_pred.shape:
        raise AnalysisError("labels and predictions of a trial differ in length")
    try:
        slip, failed, picked = (
            classes.index(c) for c in ("slip", "failed_grasp", "successful_pick")
        )
    except ValueError as e:
        raise AnalysisError(f"classes {classes} lack a grasp state the events need") from e
    n = len(y_true)
    T, G = cfg.samples(cfg.tolerance_s), cfg.samples(cfg.merge_gap_s)
    D, R = cfg.samples(cfg.min_duration_s), cfg.samples(cfg.revert_s)
    counts = dict.fromkeys(EVENTS, 0)
    marks: list[tuple[str, int]] = []

    def count(event: str, at: int) -> None:
        counts[event] += 1
        marks.append((event, int(at)))

    def first(code: int) -> int | None:
        hits = np.flatnonzero(y_true == code)
        return int(hits[0]) if len(hits) else None

    s, f = first(picked), first(failed)
    end = s if s is not None else f if f is not None else n
    outcome = "successful_pick" if s is not None else "failed_grasp" if f is not None else "held"
    intervals = [(max(0, a - T), min(n, b + T)) for a, b in runs(y_true == slip)]
    slip_eps = episodes(y_pred == slip, G)
    pick_eps = episodes(y_pred == picked, G)
    fail_eps = episodes(y_pred == failed, G)

    def lasting(eps):
        return [ep for ep in eps if ep[1] - ep[0] >= D]

    for (a, b), raw in zip(intervals, runs(y_true == slip), strict=True):
        if not any(_overlaps(ep, a, b) for ep in slip_eps):
            count("missed_slip", raw[0])
    for ep in lasting(slip_eps):
        if not any(_overlaps(ep, a, b) for a, b in intervals):
            count("false_slip", ep[0])

    connected = [ep for ep in pick_eps if s is not None and _overlaps(ep, s - T, n)]
    if s is not None and not connected:
        count("missed_successful_pick", s)
    for ep in lasting(pick_eps):
        if ep[0] < end - T:
            count("false_successful_pick", ep[0])

    if f is not None:
        as_pick = [r for r in runs(y_pred[f:] == picked) if r[1] - r[0] >= R]
        if not any(_overlaps(ep, f - T, n) for ep in fail_eps):
            count("missed_failed_grasp", f)
        elif as_pick:
            count("missed_failed_grasp", f + as_pick[0][0])
    for ep in lasting(fail_eps):
        if f is None or ep[0] < f - T:
            count("false_failed_grasp", ep[0])

    if connected:
        p = connected[0][0]
        reverts = [r for r in runs(y_pred[p:] != picked) if r[1] - r[0] >= R]
        if reverts:
            count("unsustained_successful_pick", p + reverts[0][0])
    return TrialEvents(trial_id, outcome, counts, sorted(marks, key=lambda m: m[1]), len(intervals))


def count_events(
    y_true: np.ndarray,
    y_pred: np.ndarray,
    groups: np.ndarray,
    classes: list[str],
    config: EventConfig | None = None,
) -> dict:
    """Event counts summed over the trials of a split, with what they are out of."""
    cfg = config or EventConfig()
    bounds = trial_bounds(groups)
    trials = [
        trial_events(y_true[a:b], y_pred[a:b], classes, cfg, str(groups[a]))
        for a, b in zip(bounds[:-1], bounds[1:], strict=True)
    ]
    outcomes = [t.outcome for t in trials]
    return {
        "counts": {ev: sum(t.counts[ev] for t in trials) for ev in EVENTS},
        "out_of": {
            "trials": len(trials),
            "slip_intervals": sum(t.slip_intervals for t in trials),
            "successful_pick": outcomes.count("successful_pick"),
            "failed_grasp": outcomes.count("failed_grasp"),
            "held": outcomes.count("held"),
        },
        "config": cfg.as_dict(),
        "trials": trials,
    }
