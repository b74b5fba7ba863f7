"""Label a session: automatic proposals, a person's review, and scoring against truth."""

from dataclasses import dataclass
from pathlib import Path

from acquisition.session import open_session
from datasets.autolabel import AutoLabelConfig, propose
from datasets.errors import LabelError
from datasets.labels import REVIEWED, TrialLabels, file_sha256, now_iso, read_labels, write_labels
from datasets.score import TrialScore, score_trial
from datasets.sources import finished_trials, trial_files_by_kind
from datasets.trialdata import TRUTH, read_trial


@dataclass
class LabelResult:
    trial: int
    status: str  # written | unchanged | kept-reviewed | skipped
    labels: TrialLabels | None = None  # what is on file afterwards
    proposed: TrialLabels | None = None
    score: TrialScore | None = None
    message: str = ""


def trial_files(session_dir: Path, trials: list[int] | None = None) -> list[tuple[int, Path]]:
    """(number, path) of each trial's newest finished file, optionally only `trials`."""
    session = open_session(session_dir)
    out = [(n, p) for n, p in finished_trials(session.path) if trials is None or n in trials]
    if trials is not None:
        missing = sorted(set(trials) - {n for n, _ in out})
        if missing:
            raise LabelError(f"{session.path} has no finished trial {', '.join(map(str, missing))}")
    return out


def label_session(
    session_dir: Path,
    config: AutoLabelConfig | None = None,
    trials: list[int] | None = None,
    score: bool = False,
) -> list[LabelResult]:
    """Propose labels for each finished trial and write them; never over a person's."""
    session_dir = open_session(session_dir).path
    results = []
    for n, kinds in sorted(trial_files_by_kind(session_dir).items()):
        if not kinds.get("final") and (trials is None or n in trials):
            what = ".partial" if kinds.get("partial") else "recovered copy"
            message = f"crashed mid-trial (only a {what}), not labelled"
            results.append(LabelResult(n, "skipped", message=message))
    for n, path in trial_files(session_dir, trials):
        trial = read_trial(path, truth=score)
        if score and trial.truth_state is None:
            raise LabelError(
                f"{path.name} has no {TRUTH}: scoring against the truth needs a simulated session"
            )
        status = trial.outcome.get("status", "complete")
        if status != "complete":
            results.append(LabelResult(n, "skipped", message=f"recording {status}, not labelled"))
            continue
        proposed = propose(trial, file_sha256(path), config, number=n)
        what, on_file = write_labels(session_dir, proposed)
        result = LabelResult(n, what, on_file, proposed)
        if what == "kept-reviewed":
            result.message = f"kept the labels reviewed by {on_file.labeller}"
            if on_file.file != path.name or on_file.file_sha256 != proposed.file_sha256:
                result.message += f", which are for {on_file.file}, not {path.name}: review again"
        if score:
            result.score = score_trial(trial, proposed)
        results.append(result)
    return sorted(results, key=lambda r: r.trial)


def review_trial(
    session_dir: Path,
    trial: int,
    reviewer: str,
    slips: list[tuple[float, float]] | None = None,
    separation_s: float | None = None,
    failure_s: float | None = None,
    ends: bool = False,
    reject: str | None = None,
    note: str = "",
) -> TrialLabels:
    """Write a person's labels for one trial; times are seconds since the trial's start.

    Starts from the labels on file (automatic or reviewed) and replaces what is given:
    `slips` replaces every slip interval; `separation_s` or `failure_s` sets how the
    grasp ended (`ends` with neither says it never ended); `reject` marks the trial as
    failing review, with the reason. With nothing given the labels are accepted as they
    are, now as the reviewer's.
    """
    if not reviewer.strip():
        raise LabelError("a review needs the reviewer's name")
    session_dir = Path(session_dir)
    [(_, path)] = trial_files(session_dir, [trial])
    old = read_labels(session_dir, trial)
    if old is None:
        raise LabelError(
            f"trial {trial} has no labels to review yet; run `rig label {session_dir}` first"
        )
    sha = file_sha256(path)
    if old.file_sha256 != sha:
        raise LabelError(f"the labels of trial {trial} were made for another version of its file")
    t0 = old.trial_start_ns

    def ns(seconds: float) -> int:
        return t0 + int(round(seconds * 1e9))

    separation, failure = old.separation_ns, old.failure_ns
    if separation_s is not None and failure_s is not None:
        raise LabelError("a trial ends in a separation or a failure, not both")
    if separation_s is not None:
        separation, failure = ns(separation_s), None
    elif failure_s is not None:
        separation, failure = None, ns(failure_s)
    elif ends:
        separation = failure = None
    new_slips = old.slips if slips is None else [(ns(a), ns(b)) for a, b in slips]
    end = failure if failure is not None else separation
    if end is not None:
        new_slips = [(a, min(b, end)) for a, b in new_slips if a < end]
    labels = TrialLabels(
        trial=trial,
        file=old.file,
        file_sha256=sha,
        slips=new_slips,
        separation_ns=separation,
        failure_ns=failure,
        source=REVIEWED,
        labeller=reviewer.strip(),
        created=now_iso(),
        method={"name": "review", "based_on_revision": old.revision},
        trial_start_ns=t0,
        qa="fail" if reject else "pass",
        note=reject or note,
    )
    _, on_file = write_labels(session_dir, labels)
    return on_file
