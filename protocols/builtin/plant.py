"""`plant`: a fruit on a plant, the randomised pull from where the operator put the gripper.

No string and no magnet: the operator brings the open gripper to a fruit on a plant (the
xArm in manual, free-drive mode: they move it by hand) and confirms at the console; the
drawn pull then runs from that taught pose, checked against the workspace box and speed
caps before anything moves, and the outcome is what the plant does (the pedicel breaks
at its abscission joint, or the fruit slips out). On the simulated rig it runs on the
plant world (`[sim] mount = "plant"`), whose simulated operator seats the gripper at
the fruit. `rig dataset build --plant SESSION…` takes these sessions for the Plant Data
column.

`plant-mixed` is the same trial with two thirds of the trials, drawn from the session
seed and recorded in the schedule, closing the gripper at a light grip (the pressure
regulator at `LIGHT_GRIP` of the working pressure) so that the fruit mostly slips out
before its pedicel breaks: a plant session then holds about as many failed grasps as
picks, as the paper's 15/15 plant set did (it says the trials "were equally divided",
not how). Needs `[outputs.pressure]`.
"""

from protocols.context import TrialContext
from protocols.spec import TrialSpec


def plant_trial(trial: TrialContext) -> None:
    """Teach the pose, record, close, pull from there, post-roll, open, return home."""
    trial.teach()
    with trial.recording():
        trial.close_gripper()
        trial.pull()
        trial.post_roll()
    trial.open_gripper()
    trial.return_home()


PLANT = TrialSpec(
    name="plant",
    summary="a fruit on a plant: the pull from the pose the operator teaches in free-drive",
    plan=plant_trial,
    mount="plant",
    operator_steps=("bring the gripper to a fruit on the plant (free-drive) and confirm",),
)

# the regulator's setting in a light-grip trial, fraction of the working pressure. At the
# working pressure the grip holds 1.7–7.6 N against a pedicel that breaks at 0.9–2.5 N
# (less pulled at an angle), so nearly every trial picks. Only the pressure beyond what
# bends the fingers to the fruit (0.15–0.38 of the working one, by its size) presses on
# it, so at 0.4 the grip holds 3–29 % of that, and still reaches the smallest fruit.
# Chosen on pilot plant sessions (seeds 8200, 8300): 22 of 30 light trials failed, and
# none of 30 at the working pressure.
LIGHT_GRIP = 0.4
# the share of light trials: half the outcomes failed grasps at the pilots' rates (0.5 /
# (22/30) = 0.68)
LIGHT_SHARE = 2 / 3

PLANT_MIXED = TrialSpec(
    name="plant-mixed",
    summary="a fruit on a plant, 2/3 of the trials at a light grip: picks and failed grasps",
    plan=plant_trial,
    mount="plant",
    operator_steps=PLANT.operator_steps,
    light_grip_share=LIGHT_SHARE,
    light_grip_fraction=LIGHT_GRIP,
)
