"""`pick-assist`: the `pick` trial with the live grasp state in the loop.

The string hangs from the release magnet as in `pick`, and the operator (or the
simulated one) fires the release when the tension is high. Meanwhile the online
classifier (`rig run --classifier MODEL`) decides on every `/board` sample, and the plan
acts on what it says during the pull:

- `slip` (at least `[correction] min_probability` sure, about a sample at most
  `max_age_ms` old): the actions the rig file's `[correction]` allows, in order (back
  off a few millimetres along the pull, pause, raise the grip where the rig has a
  pressure regulator, go on slower), then the pull goes on; at most `max_corrections`
  times a trial, and again only after the state has left `slip`;
- `failed_grasp`: stop and return at once;
- `successful_pick`: stop pulling and return.

Each action is a `corrective_action` event on `/events` with the state, its
probability, the sample it decided on and the latency from that sample's arrival to the
command. Without a classifier, or when it fails or lags, the pull runs as `pick` does:
the trial goes on uncorrected, and its outcome counts the classifier's faults.
"""

from protocols.context import TrialContext
from protocols.spec import TrialSpec

ENDINGS = {"failed_grasp": "failed grasp", "successful_pick": "successful pick"}


def assist_trial(trial: TrialContext) -> None:
    """Seat, record, close, pull while correcting slips, post-roll, open, return home."""
    cfg = trial.correction
    trial.seat()
    with trial.recording():
        trial.close_gripper()
        trial.start_pull()
        corrections, armed = 0, True

        def acts() -> bool:
            nonlocal armed
            d = trial.grasp_state()
            if d is None:
                return False
            if d.state in ENDINGS:
                return d.probability >= cfg.min_probability
            if d.state != "slip":
                armed = True
                return False
            return armed and corrections < cfg.max_corrections and (
                d.probability >= cfg.min_probability
            )

        while trial.finish_pull(until=acts):
            decision = trial.grasp_state()
            if decision is None:  # went stale between the check and now: look again
                continue
            if decision.state in ENDINGS:
                trial.end_pull(decision, ENDINGS[decision.state])
                break
            corrections += 1
            armed = False
            trial.correct_slip(decision)
        trial.post_roll()
    trial.open_gripper()
    trial.return_home()


PICK_ASSIST = TrialSpec(
    name="pick-assist",
    summary="pick, with the online classifier correcting slips during the pull (--classifier)",
    plan=assist_trial,
    mount="magnet",
    operator_steps=("seat the tomato", "fire the release"),
)
