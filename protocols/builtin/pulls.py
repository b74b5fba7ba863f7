"""`slip`, `pick` and `mixed`: the paper's two protocols, one plan with the string in two places.

`slip` ties the string to a fixed point on the stand: the pull builds tension until it
exceeds what the grip's friction holds, the fruit slides and, mostly, leaves the fingers.
`pick` hangs it from the electromagnetic quick release, which the operator fires when the
tension is high: most trials end as successful picks. What happens is the fruit's doing;
the plan is the same. `mixed` draws, per trial, which of the two the string is tied to
(half the trials each, in an order drawn from the session seed and recorded in the
schedule), so one session holds slips and picks: a dataset split by session is then not
split by protocol. The console tells the person where to tie it before each trial, and
the release fires only in the magnet's trials.

`mixed-grips` is `mixed` with a fifth of its trials closing the gripper at
`plant-mixed`'s light grip, so that a lab set recorded with it has seen every gripper
setting a plant set recorded with `plant-mixed` uses.
"""

import dataclasses

from protocols.builtin.plant import LIGHT_GRIP
from protocols.context import TrialContext
from protocols.spec import TrialSpec


def pull_trial(trial: TrialContext) -> None:
    """One trial of the paper's protocols.

    Seat the tomato, start recording, close the gripper, pull 180 mm in −X to the drawn
    Y and Z at the drawn speed (the operator may fire the release meanwhile, where the
    string is on the magnet), keep recording for a short post-roll, stop recording, open
    the gripper and return home.
    """
    trial.seat()
    with trial.recording():
        trial.close_gripper()
        trial.pull()
        trial.post_roll()
    trial.open_gripper()
    trial.return_home()


SLIP = TrialSpec(
    name="slip",
    summary="string on the fixed point: the pull makes the fruit slip and, mostly, fail",
    plan=pull_trial,
    mount="fixed_point",
)

PICK = TrialSpec(
    name="pick",
    summary="string on the release magnet: the operator releases when tension is high",
    plan=pull_trial,
    mount="magnet",
    operator_steps=("seat the tomato", "fire the release"),
)

MIXED = TrialSpec(
    name="mixed",
    summary="string on the fixed point or the magnet, drawn per trial: slips and picks",
    plan=pull_trial,
    mount="mixed",
    operator_steps=(
        "tie the string where the console says (fixed point or release magnet)",
        "seat the tomato",
        "fire the release in the magnet's trials",
    ),
)

# the share of a lab session's trials at the plant's light grip. A plant set made with
# `plant-mixed` fails its fruit at that grip, where the empty fingers stop short of
# each other (0.24 rad of free bend at 0.4, the fingertips meet at 0.41) and nothing
# knocks the tension sensor's pins free, so it goes on reading about 280 counts; few
# trials at the working pressure end that way, and forests trained on those alone
# called every such failure a held fruit (IMU/Tension: 18 of 18 plant failures missed,
# and 18 slips; with 34 light trials among 350 lab trials, none). A fifth keeps most
# of the lab set at the working pressure, as the paper's.
LAB_LIGHT_SHARE = 1 / 5

MIXED_GRIPS = dataclasses.replace(
    MIXED,
    name="mixed-grips",
    summary="mixed, a fifth of the trials at plant-mixed's light grip: a lab set for a plant set",
    light_grip_share=LAB_LIGHT_SHARE,
    light_grip_fraction=LIGHT_GRIP,
)
