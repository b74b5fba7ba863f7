"""`plant`: a fruit on a plant, the randomised pull from where the operator put the gripper.

No string and no magnet: the operator brings the open gripper to a fruit on a plant (the
xArm in manual, free-drive mode: they move it by hand) and confirms at the console; the
drawn pull then runs from that taught pose, checked against the workspace box and speed
caps before anything moves, and the outcome is what the plant does (the pedicel breaks
at its abscission joint, or the fruit slips out). On the simulated rig it runs on the
plant world (`[sim] mount = "plant"`), whose simulated operator seats the gripper at
the fruit. `rig dataset build --plant SESSION…` takes these sessions for the Plant Data
column.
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
