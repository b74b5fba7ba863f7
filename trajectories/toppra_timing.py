"""toppra time parametrisation of a straight path, with arc length as a 4th coordinate.

toppra bounds each path coordinate separately, so bounding x, y, z would let the TCP
speed exceed the cruise speed on a diagonal. Bounding the arc length s instead gives an
exact bound on |v| and |a|; `ParametrizeConstAccel` avoids the spline parametriser's
≈0.1 % overshoot.
"""

import numpy as np

from trajectories.profile import _grid

_UNBOUNDED = 1e9


def toppra_arc_length(length: float, speed: float, accel: float):
    """Return (t, s) sampled at 1 kHz, or None when toppra is missing or fails."""
    try:
        import toppra
        import toppra.algorithm
        import toppra.constraint
    except ImportError:
        return None
    toppra.setup_logging("WARNING")
    waypoints = np.array([[0.0, 0.0], [length, length]])
    path = toppra.SplineInterpolator(np.array([0.0, length]), waypoints)
    v_lim = np.array([[-_UNBOUNDED, _UNBOUNDED], [-speed, speed]])
    a_lim = np.array([[-_UNBOUNDED, _UNBOUNDED], [-accel, accel]])
    problem = toppra.algorithm.TOPPRA(
        [
            toppra.constraint.JointVelocityConstraint(v_lim),
            toppra.constraint.JointAccelerationConstraint(a_lim),
        ],
        path,
        parametrizer="ParametrizeConstAccel",
        gridpoints=np.linspace(0.0, length, 401),
    )
    trajectory = problem.compute_trajectory(0, 0)
    if trajectory is None:
        return None
    t = _grid(float(trajectory.duration))
    s = np.clip(trajectory(t)[:, 1], 0.0, length)
    return t, s
