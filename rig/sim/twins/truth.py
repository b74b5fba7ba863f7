"""`/sim/truth`: the simulator's true grasp state at the board's rate."""

from rig.features import Feature
from rig.samples import SimTruth
from rig.sim.twins.stream import SimStream


class SimTruthStream(SimStream):
    """The state and displacement of the fruit, for scoring labels and models."""

    topic = "/sim/truth"
    message_type = SimTruth
    name = "simulator truth"
    features = (
        Feature("state", "str", (), "", "no_slip, slip, failed_grasp or successful_pick"),
        Feature("displacement_mm", "float32", (), "mm", "fruit slid from its seat"),
    )

    def measure(self, t_ns: int) -> SimTruth:
        return truth_of(self.world)


def truth_of(world) -> SimTruth:
    """The true grasp state of `world` now."""
    g = world.grasp
    if g is None:
        return SimTruth(
            state="no_slip",
            displacement_mm=0.0,
            slip_speed_mm_s=0.0,
            tension_n=0.0,
            normal_force_n=0.0,
            anchored=True,
            in_grasp=False,
        )
    return SimTruth(
        state=g.state,
        displacement_mm=round(g.u_mm, 4),
        slip_speed_mm_s=round(g.u_speed_mm_s, 3),
        tension_n=round(g.tension_n, 4),
        normal_force_n=round(g.normal_n, 4),
        anchored=g.anchored,
        in_grasp=g.in_grasp,
    )
