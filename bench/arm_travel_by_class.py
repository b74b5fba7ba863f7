"""How far the arm has pulled at each labelled board sample, class by class.

A camera under the gripper looks past the fruit along the pull (on the lab rig, most
likely at the stand the string is tied to), and that view recedes as the arm pulls.
The simulated camera's background holds still (`docs/simulation.md`, "What is
simplified or left out"), so this measures what such a cue could carry: the
distribution of the arm's travel from its first pose per class, and how well one
threshold on it alone parts no slip from successful pick. It reads the trial files
(`/arm/state`, `/board`), each checked against its journal first, and the labels
`rig label` wrote; nothing else.

    .venv/bin/python bench/arm_travel_by_class.py sessions/<session> [more sessions]
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from acquisition.reader import open_trial
from datasets.errors import DatasetError
from datasets.labelling import trial_files, verified_trial_file
from datasets.labels import read_labels
from rig.errors import RigError
from rig.samples import GRASP_STATES


def travel_by_class(session: Path) -> dict[str, list[np.ndarray]]:
    """Arm travel (mm, from the trial's first pose) at each board sample, by label class."""
    out: dict[str, list[np.ndarray]] = {name: [] for name in GRASP_STATES}
    for trial, path in trial_files(session):
        labels = read_labels(session, trial)
        if labels is None:
            raise DatasetError(f"{session}: trial {trial} has no labels; run `rig label` first")
        verified_trial_file(session, path)  # against the journal's sha256, as `rig` does
        arm_t, poses, board_t = [], [], []
        for message in open_trial(path).messages("/arm/state", "/board"):
            if message.topic == "/arm/state":
                assert isinstance(message.data, dict)  # a JSON channel: decoded to a dict
                arm_t.append(message.log_time_ns)
                poses.append(message.data["pose"][:3])
            else:
                board_t.append(message.log_time_ns)
        xyz = np.asarray(poses, dtype=float)
        travel = np.interp(board_t, arm_t, np.linalg.norm(xyz - xyz[0], axis=1))
        classes = labels.classes(np.asarray(board_t, dtype=np.int64))
        for code, name in enumerate(GRASP_STATES):
            out[name].append(travel[classes == code])
    return out


def best_threshold(no_slip: np.ndarray, pick: np.ndarray) -> tuple[float, float, float, float]:
    """(accuracy, threshold mm, no-slip F1, pick F1) of the best `travel >= t` → pick."""
    best = (-1.0, 0.0)
    for t in np.arange(0.0, max(no_slip.max(), pick.max()) + 1.0, 1.0):
        right = np.sum(no_slip < t) + np.sum(pick >= t)
        best = max(best, (right / (len(no_slip) + len(pick)), float(t)))
    accuracy, t = best
    tp, fp = np.sum(pick >= t), np.sum(no_slip >= t)
    tn, fn = np.sum(no_slip < t), np.sum(pick < t)
    return accuracy, t, 2 * tn / (2 * tn + fn + fp), 2 * tp / (2 * tp + fp + fn)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("sessions", type=Path, nargs="+", help="labelled session folders")
    args = p.parse_args(argv)
    pooled: dict[str, list[np.ndarray]] = {name: [] for name in GRASP_STATES}
    for session in args.sessions:
        try:
            found = travel_by_class(session)
        except (RigError, OSError) as e:  # a one-line answer, as `rig` gives
            print(f"error: {e}", file=sys.stderr)
            return 2
        for name, parts in found.items():
            pooled[name] += parts
    print("class            samples   travel (mm): 5th / 50th / 95th percentile")
    joined = {
        name: np.concatenate(parts) if parts else np.empty(0) for name, parts in pooled.items()
    }
    for name, v in joined.items():
        if len(v):
            q = np.percentile(v, [5, 50, 95])
            print(f"{name:16s} {len(v):8d}   {q[0]:6.1f} / {q[1]:6.1f} / {q[2]:6.1f}")
    if len(joined["no_slip"]) and len(joined["successful_pick"]):
        accuracy, t, f1_ns, f1_pick = best_threshold(joined["no_slip"], joined["successful_pick"])
        print(
            f"travel alone, no slip against successful pick: {100 * accuracy:.1f} % right at "
            f"{t:.0f} mm (F1 no slip {100 * f1_ns:.0f}, successful pick {100 * f1_pick:.0f})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
