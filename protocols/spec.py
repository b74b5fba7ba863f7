"""A protocol: its name, its plan for one trial, and what it needs of the rig and the person.

A lab adds one by writing a plan (a function over a `TrialContext`) and a `TrialSpec`
that names it, and registering the spec under the `rig.protocols` entry-point group of
its own package (`docs/protocols.md` shows a complete example). The suite's own `slip`
and `pick` are registered the same way.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:
    from protocols.context import TrialContext

# where the person ties the string each trial: a fixed point on the stand, or the
# electromagnetic quick release that the operator (or the plan) fires; `plant`: no string
# and no magnet, a fruit on a plant that the operator brings the gripper to
Mount = Literal["fixed_point", "magnet", "plant"]
# a protocol's mount: one for every trial, or `mixed`: drawn per trial (fixed point or
# magnet) from the session seed (`protocols.schedule.draw_mounts`), recorded in the schedule
MountPlan = Literal["fixed_point", "magnet", "plant", "mixed"]
MOUNT_WORDS: dict[str, str] = {"fixed_point": "the fixed point", "magnet": "the release magnet"}
Plan = Callable[["TrialContext"], None]


@dataclass(frozen=True)
class TrialSpec:
    """One protocol.

    Attributes:
        name: what `rig run --protocol` takes and `session.json` records.
        summary: one line for `rig protocols`.
        plan: runs one trial (`TrialContext` offers every step it may take).
        mount: where the string is tied; the release fires only in a trial on the
            `magnet`; `plant`: a fruit on a plant (on the simulated rig, the plant
            world); `mixed`: each trial's mount is drawn (`magnet_fraction` of them on the
            magnet, the rest on the fixed point) and the operator is told it.
        magnet_fraction: the share of a `mixed` protocol's trials on the magnet.
        light_grip_share: the share of the trials (drawn per trial from the session seed,
            recorded in the schedule) whose gripper closes at `light_grip_fraction` of the
            working pressure instead of at it; needs the rig's pressure regulator
            (`[outputs.pressure]`). 0: every trial at the working pressure.
        light_grip_fraction: the regulator's setting in those trials.
        operator_steps: what a person does at the real rig each trial; a protocol that
            lists any refuses to run headless on the real rig.
    """

    name: str
    summary: str
    plan: Plan
    mount: MountPlan = "fixed_point"
    operator_steps: tuple[str, ...] = ("seat the tomato",)
    magnet_fraction: float = 0.5
    light_grip_share: float = 0.0
    light_grip_fraction: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.light_grip_share <= 1.0:
            raise ValueError(f"{self.name}: light_grip_share is a share, 0 to 1")
        if self.light_grip_share and not 0.0 < self.light_grip_fraction < 1.0:
            raise ValueError(f"{self.name}: a light grip is a fraction of the working pressure")

    @property
    def draws_grip(self) -> bool:
        """Whether each trial's grip (working or light pressure) is drawn and recorded."""
        return self.light_grip_share > 0

    @property
    def release_allowed(self) -> bool:
        """Whether the release magnet may fire in any of this protocol's trials."""
        return self.mount in ("magnet", "mixed")

    @property
    def mixed(self) -> bool:
        """Whether each trial's mount is drawn (and recorded) rather than the protocol's."""
        return self.mount == "mixed"

    @property
    def needs_person(self) -> bool:
        """Whether the real rig needs someone at the console for this protocol."""
        return bool(self.operator_steps)
