"""Label a session: automatic proposals, a person's review, and scoring against truth."""

import math
from dataclasses import dataclass
from pathlib import Path

from acquisition.integrity import FileCheck, check_trial_file, journal_hashes
from acquisition.integrity import check_file as _check_file
from acquisition.session import open_session
from datasets.autolabel import AutoLabelConfig, propose
from datasets.errors import LabelError
from datasets.labels import REVIEWED, TrialLabels, now_iso, read_labels, write_labels
from datasets.score import TrialScore, score_trial
from datasets.sources import finished_trials, trial_files_by_kind
from datasets.trialdata import TRUTH, read_trial


@dataclass
class LabelResult:
    trial: int
    status: str  # written | unchanged | kept-reviewed | skipped | corrupt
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
    hashes = journal_hashes(open_session(session_dir))
    for n, path in trial_files(session_dir, trials):
        check = _check_file(path, hashes.get(path.name))
        if not check.intact or check.sha256 is None:  # an intact file's check has its hash
            results.append(LabelResult(n, "corrupt", message=corrupt_message(check)))
            continue
        trial = read_trial(path, truth=score)
        if score and trial.truth_state is None:
            raise LabelError(
                f"{path.name} has no {TRUTH}: scoring against the truth needs a simulated session"
            )
        status = trial.outcome.get("status", "complete")
        if status != "complete":
            results.append(LabelResult(n, "skipped", message=f"recording {status}, not labelled"))
            continue
        proposed = propose(trial, check.sha256, config, number=n)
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


def corrupt_message(check: FileCheck) -> str:
    """Why a corrupt file is not labelled, and that what is on file stays."""
    return (
        f"{check.path.name} is corrupt: {check.problem}; not labelled, and any labels on "
        "file are kept as they are"
    )


def verified_trial_file(session_dir: Path, path: Path) -> FileCheck:
    """The check of one trial file against its session's journal; LabelError if corrupt."""
    check = check_trial_file(open_session(session_dir), path)
    if not check.intact:
        raise LabelError(corrupt_message(check))
    return check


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
    check = verified_trial_file(session_dir, path)
    sha = check.sha256
    if old.file_sha256 != sha:
        raise LabelError(
            f"the labels of trial {trial} were made for another version of its file; run "
            f"`rig label {session_dir} --trial {trial}` first"
        )
    t0 = old.trial_start_ns
    length_s = _trial_length_s(path, t0)
    _check_times(length_s, slips, separation_s, failure_s)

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


def _trial_length_s(path: Path, t0: int) -> float:
    """Seconds from the trial's start to its last recorded message."""
    from acquisition.reader import open_trial

    stats = open_trial(path).summary.statistics
    return max(0.0, (stats.message_end_time - t0) / 1e9) if stats else math.inf


def _check_times(
    length_s: float,
    slips: list[tuple[float, float]] | None,
    separation_s: float | None,
    failure_s: float | None,
) -> None:
    """Every reviewed time lies inside the trial, slips are ordered and end by the end."""
    span = f"the trial runs from 0 to {length_s:.2f} s"
    given = [("separation", separation_s), ("failure", failure_s)]
    for a, b in slips or []:
        given += [("slip start", a), ("slip end", b)]
    for what, t in given:
        if t is None:
            continue
        if not math.isfinite(t) or not 0 <= t <= length_s:
            raise LabelError(f"the {what} at {t:g} s is outside the trial: {span}")
    ordered = sorted(slips or [])
    for (a, b), (c, _) in zip(ordered, ordered[1:], strict=False):
        if c < b:
            raise LabelError(f"the slips {a:g}–{b:g} s and from {c:g} s overlap; give them apart")
    end = failure_s if failure_s is not None else separation_s
    for a, b in ordered:
        if end is not None and b > end:
            what = "failure" if failure_s is not None else "separation"
            raise LabelError(
                f"the slip {a:g}–{b:g} s runs past the {what} at {end:g} s: a slip ends by then"
            )
