"""Score labels against the simulator's `/sim/truth`.

- **agreement**: the fraction of board samples whose labelled class equals the true state
  (truth held onto the board timeline);
- **event-time error**: |labelled − true| time of the separation and of the failure,
  the true time being the first sample in that state; a labelled event with no true one,
  or the reverse, is counted as wrong and has no error;
- **slips found**: a true slip interval (a run of `slip` samples) counts as found when a
  labelled slip interval overlaps it; only true slips longer than `min_slip_s` (0.1 s)
  are required.
"""

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from datasets.align import hold
from datasets.labels import CLASS_CODES, TrialLabels
from datasets.trialdata import TrialData


@dataclass
class TrialScore:
    trial: int
    samples: int
    agree: int
    true_outcome: str
    outcome: str
    separation_error_s: float | None = None
    failure_error_s: float | None = None
    slips_required: int = 0
    slips_found: int = 0
    slip_onset_errors_s: list[float] = field(default_factory=list)

    @property
    def agreement(self) -> float:
        return self.agree / self.samples if self.samples else 1.0


def truth_events(trial: TrialData) -> dict:
    """Separation, failure and slip runs of the truth, on the board timeline."""
    t = trial.board_t
    states = hold(*trial.truth_states(), t)
    codes = np.array([CLASS_CODES[s] for s in states], dtype=np.int8)
    out: dict[str, Any] = {"codes": codes, "separation_ns": None, "failure_ns": None, "slips": []}
    for name, key in (("successful_pick", "separation_ns"), ("failed_grasp", "failure_ns")):
        hit = np.flatnonzero(codes == CLASS_CODES[name])
        if len(hit):
            out[key] = int(t[hit[0]])
    slip = np.concatenate(([0], (codes == CLASS_CODES["slip"]).astype(np.int8), [0]))
    edges = np.flatnonzero(np.diff(slip))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        out["slips"].append((int(t[a]), int(t[b]) if b < len(t) else int(t[-1]) + 1))
    first_end = [v for v in (out["separation_ns"], out["failure_ns"]) if v is not None]
    out["outcome"] = (
        "no_slip"
        if not first_end
        else ("failed_grasp" if out["failure_ns"] == min(first_end) else "successful_pick")
    )
    return out


def score_trial(trial: TrialData, labels: TrialLabels, min_slip_s: float = 0.1) -> TrialScore:
    """Compare one trial's labels with its truth; the trial must carry `/sim/truth`."""
    truth = truth_events(trial)
    predicted = labels.classes(trial.board_t)
    score = TrialScore(
        trial=labels.trial,
        samples=len(predicted),
        agree=int(np.count_nonzero(predicted == truth["codes"])),
        true_outcome=truth["outcome"],
        outcome=labels.outcome,
    )
    if truth["separation_ns"] is not None and labels.separation_ns is not None:
        score.separation_error_s = abs(labels.separation_ns - truth["separation_ns"]) / 1e9
    if truth["failure_ns"] is not None and labels.failure_ns is not None:
        score.failure_error_s = abs(labels.failure_ns - truth["failure_ns"]) / 1e9
    for a, b in truth["slips"]:
        if (b - a) / 1e9 <= min_slip_s:
            continue
        score.slips_required += 1
        overlapping = [s for s in labels.slips if s[0] < b and s[1] > a]
        if overlapping:
            score.slips_found += 1
            score.slip_onset_errors_s.append(abs(overlapping[0][0] - a) / 1e9)
    return score


@dataclass
class SessionScore:
    trials: list[TrialScore]

    @property
    def agreement(self) -> float:
        samples = sum(s.samples for s in self.trials)
        return sum(s.agree for s in self.trials) / samples if samples else 1.0

    def _errors(self, name: str) -> list[float]:
        return [getattr(s, name) for s in self.trials if getattr(s, name) is not None]

    def median_error_s(self, name: str) -> float | None:
        e = self._errors(name)
        return float(np.median(e)) if e else None

    def max_error_s(self, name: str) -> float | None:
        e = self._errors(name)
        return float(np.max(e)) if e else None

    @property
    def slips_required(self) -> int:
        return sum(s.slips_required for s in self.trials)

    @property
    def slips_found(self) -> int:
        return sum(s.slips_found for s in self.trials)

    @property
    def outcome_mismatches(self) -> int:
        return sum(s.true_outcome != s.outcome for s in self.trials)

    def slip_onset_median_s(self) -> float | None:
        e = [x for s in self.trials for x in s.slip_onset_errors_s]
        return float(np.median(e)) if e else None
