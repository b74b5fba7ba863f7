"""Pick a session up where it stopped: recover what a crash left, find what is left to run.

Nothing is overwritten or deleted: a leftover `.partial` is kept and recovered beside
itself as `.recovered.mcap` (status `crashed`); a trial that has no good file yet is run
again into a new file (`trial-NNNN.rN.mcap`) that supersedes the older ones.
"""

from dataclasses import dataclass, field

from acquisition import Session
from acquisition.integrity import check_file
from acquisition.recovery import free_space, recover_trials, space_needed, to_recover
from rig.errors import RecordingError


@dataclass
class ResumePlan:
    """What `rig run --resume` found and what it will run."""

    trials: list[int]  # still to run, in schedule order
    good: dict[int, str] = field(default_factory=dict)  # trial -> the file that stands
    recovered: list[str] = field(default_factory=list)  # partials recovered just now
    problems: list[str] = field(default_factory=list)


def plan_resume(session: Session, n: int, min_free_mb: float = 0.0) -> ResumePlan:
    """List the trials to run again, check the disk, then recover leftover partials.

    A trial stands when its newest attempt is a finished file that the journal records as
    finished with the same sha256 and without a failed quality gate. Before anything is
    written (a recovered copy, a journal line) the disk must hold the copies of the
    crashed trials and, if a trial is to run, `min_free_mb` more: otherwise it refuses
    with the space it needs, and nothing on disk has changed.
    """
    plan = standing(session, n)
    partials = to_recover(session)
    recovery = space_needed(partials)
    need = recovery + (int(min_free_mb * 1e6) if plan.trials else 0)
    free = free_space(session.path)
    if free < need:
        parts = [f"{_mb(recovery)} MB to recover {len(partials)} crashed trial(s)"] * bool(partials)
        if plan.trials:
            parts.append(f"the {min_free_mb:g} MB a trial needs ([qa] min_free_disk_mb)")
        raise RecordingError(
            f"not enough space to resume {session.path}: it needs {_mb(need)} MB free "
            f"({' and '.join(parts)}) and {_mb(free)} MB are; free some space, then resume "
            "the session (nothing was changed)"
        )
    plan.recovered = [r.partial.name for r in recover_trials(session) if not r.earlier]
    return plan


def standing(session: Session, n: int) -> ResumePlan:
    """Which trials stand and which are to run again; reads, never writes."""
    last_word: dict[str, dict] = {}
    for entry in session.journal.entries():
        if entry.get("kind") in ("trial_finished", "trial_aborted") and entry.get("file"):
            last_word[entry["file"]] = entry
    good, problems = {}, []
    for index in range(1, n + 1):
        latest = session.latest_attempt(index)
        if latest is None or latest.state != "finished":
            continue
        word = last_word.get(latest.path.name)
        if word is None or word["kind"] != "trial_finished" or word.get("qa") == "fail":
            continue
        check = check_file(latest.path, word.get("sha256") or None)
        if not word.get("sha256") or not check.intact:
            problem = check.problem or "the journal recorded no sha256 for it"
            problems.append(
                f"{latest.path.name}: {problem}; it is kept as it is and the trial is run again"
            )
            continue
        good[index] = latest.path.name
    trials = [i for i in range(1, n + 1) if i not in good]
    return ResumePlan(trials, good, [], problems)


def _mb(n: int) -> str:
    return f"{n / 1e6:.1f}"
