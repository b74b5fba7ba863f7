"""Pull sampling, straight-line timing and the workspace check every motion goes through."""

import numpy as np
import pytest

from rig.config import load_rig
from rig.errors import LimitError
from rig.safety import motion_check
from trajectories import (
    Pose,
    PullParameters,
    PullRanges,
    Workspace,
    draw_pulls,
    find_violations,
    plan_line,
    pull_target,
)

HOME = Pose(350.0, 0.0, 250.0)
SPEED_TOLERANCE = 1e-3  # 0.1 %
PLANNERS = [
    pytest.param(True, "toppra", id="toppra"),
    pytest.param(False, "trapezoid", id="trapezoid"),
]
BOX = Workspace(
    x_mm=(120.0, 500.0),
    y_mm=(-120.0, 120.0),
    z_mm=(180.0, 320.0),
    max_speed_mm_s=80.0,
    max_acceleration_mm_s2=500.0,
)


def sampled_speeds(trajectory) -> np.ndarray:
    """TCP speed between consecutive samples, from the positions alone."""
    steps = np.linalg.norm(np.diff(trajectory.positions, axis=0), axis=1)
    return steps / np.diff(trajectory.times)


def sampled_accelerations(trajectory) -> np.ndarray:
    """Rate of change of the sampled speed along the line (non-uniform last step)."""
    t = trajectory.times
    v = sampled_speeds(trajectory)
    mid = (t[1:] + t[:-1]) / 2
    return np.diff(v) / np.diff(mid)


def straight_pull(speed=20.0, accel=200.0) -> PullParameters:
    return PullParameters(
        dx_mm=-180.0, dy_mm=0.0, dz_mm=0.0, speed_mm_s=speed, acceleration_mm_s2=accel
    )


# --- draw_pulls ----------------------------------------------------------------------


def test_drawn_pulls_stay_within_the_ranges_with_dx_fixed():
    ranges = PullRanges()
    pulls = draw_pulls(np.random.default_rng(42), ranges, 500)

    assert len(pulls) == 500
    for p in pulls:
        assert p.dx_mm == ranges.dx_mm == -180.0
        assert ranges.dy_mm[0] <= p.dy_mm <= ranges.dy_mm[1]
        assert ranges.dz_mm[0] <= p.dz_mm <= ranges.dz_mm[1]
        assert ranges.speed_mm_s[0] <= p.speed_mm_s <= ranges.speed_mm_s[1]
        assert p.acceleration_mm_s2 == ranges.acceleration_mm_s2


def test_drawn_pulls_cover_their_ranges():
    pulls = draw_pulls(np.random.default_rng(3), PullRanges(), 500)
    for name, (low, high) in [("dy_mm", (-40, 40)), ("dz_mm", (-15, 15)), ("speed_mm_s", (15, 25))]:
        values = np.array([getattr(p, name) for p in pulls])
        span = high - low
        assert values.min() < low + 0.05 * span, name
        assert values.max() > high - 0.05 * span, name


def test_custom_ranges_are_respected():
    ranges = PullRanges(
        dx_mm=-100.0,
        dy_mm=(5.0, 6.0),
        dz_mm=(-1.0, -0.5),
        speed_mm_s=(30.0, 31.0),
        acceleration_mm_s2=150.0,
    )
    for p in draw_pulls(np.random.default_rng(0), ranges, 100):
        assert p.dx_mm == -100.0
        assert 5.0 <= p.dy_mm <= 6.0
        assert -1.0 <= p.dz_mm <= -0.5
        assert 30.0 <= p.speed_mm_s <= 31.0
        assert p.acceleration_mm_s2 == 150.0


def test_the_same_seed_draws_the_same_pulls():
    first = draw_pulls(np.random.default_rng(2024), PullRanges(), 50)
    again = draw_pulls(np.random.default_rng(2024), PullRanges(), 50)
    other = draw_pulls(np.random.default_rng(2025), PullRanges(), 50)

    assert first == again
    assert first != other


def test_drawing_no_pulls_gives_an_empty_list():
    assert draw_pulls(np.random.default_rng(0), PullRanges(), 0) == []


def test_pull_target_displaces_the_start_and_keeps_the_orientation():
    start = Pose(350.0, 10.0, 250.0, roll=170.0, pitch=5.0, yaw=-3.0)
    pull = PullParameters(-180.0, 12.5, -4.0, 20.0, 200.0)
    target = pull_target(start, pull)

    assert (target.x, target.y, target.z) == (170.0, 22.5, 246.0)
    assert target.orientation == start.orientation


# --- plan_line -----------------------------------------------------------------------


@pytest.mark.parametrize(("use_toppra", "planner"), PLANNERS)
def test_a_pull_is_a_180_mm_line_that_ends_exactly_at_the_target(use_toppra, planner):
    pull = straight_pull()
    target = pull_target(HOME, pull)
    trajectory = plan_line(HOME, target, pull.speed_mm_s, pull.acceleration_mm_s2, use_toppra)

    assert trajectory.planner == planner
    assert trajectory.length_mm == pytest.approx(180.0, abs=1e-9)
    travelled = np.linalg.norm(np.diff(trajectory.positions, axis=0), axis=1).sum()
    assert travelled == pytest.approx(180.0, rel=1e-9)
    np.testing.assert_array_equal(trajectory.positions[0], HOME.position)
    np.testing.assert_array_equal(trajectory.positions[-1], target.position)
    assert trajectory.pose_at(trajectory.duration_s + 1.0) == target
    assert trajectory.pose_at(0.0).orientation == HOME.orientation


@pytest.mark.parametrize(("use_toppra", "planner"), PLANNERS)
def test_tcp_speed_never_exceeds_the_requested_speed(use_toppra, planner):
    pulls = draw_pulls(np.random.default_rng(11), PullRanges(), 8)
    for pull in pulls:
        target = pull_target(HOME, pull)
        trajectory = plan_line(HOME, target, pull.speed_mm_s, pull.acceleration_mm_s2, use_toppra)

        assert trajectory.planner == planner
        speeds = sampled_speeds(trajectory)
        assert speeds.max() <= pull.speed_mm_s * (1 + SPEED_TOLERANCE), pull
        # it does reach the cruise speed: the pull is long enough for a trapezoid
        assert speeds.max() >= pull.speed_mm_s * (1 - SPEED_TOLERANCE), pull
        accelerations = np.abs(sampled_accelerations(trajectory))
        assert accelerations.max() <= pull.acceleration_mm_s2 * (1 + SPEED_TOLERANCE), pull
        np.testing.assert_array_equal(trajectory.positions[-1], target.position)


@pytest.mark.parametrize(("use_toppra", "planner"), PLANNERS)
def test_a_pull_takes_length_over_speed_plus_one_ramp(use_toppra, planner):
    pull = PullParameters(-180.0, 30.0, -10.0, 22.0, 200.0)
    target = pull_target(HOME, pull)
    trajectory = plan_line(HOME, target, pull.speed_mm_s, pull.acceleration_mm_s2, use_toppra)

    length = float(np.linalg.norm(pull.displacement))
    v, a = pull.speed_mm_s, pull.acceleration_mm_s2
    expected = length / v + v / a
    assert trajectory.planner == planner
    assert trajectory.length_mm == pytest.approx(length)
    assert trajectory.duration_s == pytest.approx(expected, rel=1e-3)
    # sampled at 1 kHz from t = 0 to the end
    assert trajectory.times[0] == 0.0
    assert np.diff(trajectory.times).max() == pytest.approx(0.001)
    assert len(trajectory.times) == len(trajectory.positions)


@pytest.mark.parametrize(("use_toppra", "planner"), PLANNERS)
def test_a_short_move_has_a_triangular_profile(use_toppra, planner):
    # 0.5 mm at 20 mm/s and 200 mm/s²: the ramps alone would need 2 mm, so no cruise
    end = HOME.with_position(HOME.position + [0.0, 0.0, 0.5])
    trajectory = plan_line(HOME, end, 20.0, 200.0, use_toppra)

    peak = float(np.sqrt(0.5 * 200.0))  # 10 mm/s, half the requested speed
    speeds = sampled_speeds(trajectory)
    assert trajectory.planner == planner
    assert trajectory.duration_s == pytest.approx(2 * np.sqrt(0.5 / 200.0), rel=1e-3)
    assert speeds.max() <= peak * (1 + SPEED_TOLERANCE)
    assert speeds.max() >= peak * 0.97
    # rises to the peak at the middle, then falls: no plateau
    top = int(np.argmax(speeds))
    assert abs(trajectory.times[top] / trajectory.duration_s - 0.5) < 0.03
    assert np.all(np.diff(speeds[: top - 1]) > 0)
    assert np.all(np.diff(speeds[top + 1 :]) < 0)
    np.testing.assert_array_equal(trajectory.positions[-1], end.position)


@pytest.mark.parametrize("use_toppra", [True, False], ids=["toppra", "trapezoid"])
def test_a_zero_length_move_stays_put(use_toppra):
    trajectory = plan_line(HOME, HOME, 20.0, 200.0, use_toppra)

    assert trajectory.duration_s == 0.0
    assert trajectory.length_mm == 0.0
    assert trajectory.peak_speed_mm_s == 0.0
    np.testing.assert_array_equal(trajectory.positions, [HOME.position])
    assert trajectory.pose_at(0.5) == HOME
    assert find_violations(trajectory, BOX) == []


@pytest.mark.parametrize(("speed", "accel"), [(0.0, 200.0), (20.0, 0.0), (-5.0, 200.0)])
def test_plan_line_rejects_a_non_positive_speed_or_acceleration(speed, accel):
    with pytest.raises(ValueError, match="positive"):
        plan_line(HOME, pull_target(HOME, straight_pull()), speed, accel)


# --- find_violations and motion_check ------------------------------------------------


def test_a_safe_pull_has_no_violations():
    trajectory = plan_line(HOME, pull_target(HOME, straight_pull()), 20.0, 200.0)
    assert find_violations(trajectory, BOX) == []


def test_a_sample_outside_the_box_is_reported_with_its_axis():
    # z box is [180, 320]: a 100 mm rise from z = 250 leaves it at z = 320
    end = HOME.with_position([350.0, 0.0, 350.0])
    trajectory = plan_line(HOME, end, 20.0, 200.0, use_toppra=False)

    problems = find_violations(trajectory, BOX)
    assert len(problems) == 1
    assert problems[0].startswith("z = ")
    assert "outside the workspace [180, 320] mm" in problems[0]
    # names the first sample past the limit and when it comes
    first = int(np.flatnonzero(trajectory.positions[:, 2] > 320.0 + 1e-6)[0])
    z, t = trajectory.positions[first, 2], trajectory.times[first]
    assert problems[0].startswith(f"z = {z:.1f} mm at t = {t:.3f} s ")


def test_every_axis_outside_the_box_is_reported():
    end = HOME.with_position([100.0, 130.0, 170.0])
    trajectory = plan_line(HOME, end, 20.0, 200.0, use_toppra=False)

    problems = find_violations(trajectory, BOX)
    axes = sorted(p.split(" ")[0] for p in problems if "outside the workspace" in p)
    assert axes == ["x", "y", "z"]
    assert any("[120, 500] mm" in p for p in problems)
    assert any("[-120, 120] mm" in p for p in problems)


def test_a_speed_above_the_cap_is_reported():
    end = pull_target(HOME, straight_pull())
    trajectory = plan_line(HOME, end, 100.0, 400.0)

    problems = find_violations(trajectory, BOX)
    assert len(problems) == 1
    assert problems[0].startswith("peak speed 100.0 mm/s")
    assert "exceeds the cap of 80 mm/s" in problems[0]


def test_a_speed_at_the_cap_is_allowed():
    end = pull_target(HOME, straight_pull())
    trajectory = plan_line(HOME, end, BOX.max_speed_mm_s, 400.0)
    assert find_violations(trajectory, BOX) == []


def test_an_acceleration_above_the_cap_is_reported():
    end = pull_target(HOME, straight_pull())
    trajectory = plan_line(HOME, end, 20.0, 800.0, use_toppra=False)

    problems = find_violations(trajectory, BOX)
    assert problems == ["acceleration 800 mm/s² exceeds the cap of 500 mm/s²"]


def test_motion_check_refuses_an_unsafe_motion_and_says_what_to_fix():
    check = motion_check(BOX)
    end = HOME.with_position([350.0, 0.0, 350.0])
    trajectory = plan_line(HOME, end, 100.0, 400.0, use_toppra=False)

    with pytest.raises(LimitError) as caught:
        check(trajectory)
    message = str(caught.value)
    assert message.startswith("refusing to move: ")
    assert "z = " in message and "outside the workspace [180, 320] mm" in message
    assert "exceeds the cap of 80 mm/s" in message
    assert "[workspace] in the rig file" in message
    assert "pull ranges" in message


def test_motion_check_lets_a_safe_motion_through():
    check = motion_check(BOX)
    assert check(plan_line(HOME, pull_target(HOME, straight_pull()), 20.0, 200.0)) is None


def test_every_extreme_pull_of_the_built_in_rig_and_its_return_are_safe():
    config, _ = load_rig(None)
    check = motion_check(config.workspace.to_workspace())
    home = config.motion.home.to_pose()
    r = config.pull.to_ranges()
    for dy in r.dy_mm:
        for dz in r.dz_mm:
            pull = PullParameters(r.dx_mm, dy, dz, r.speed_mm_s[1], r.acceleration_mm_s2)
            target = pull_target(home, pull)
            check(plan_line(home, target, pull.speed_mm_s, pull.acceleration_mm_s2, False))
            back = plan_line(
                target,
                home,
                config.motion.return_speed_mm_s,
                config.motion.return_acceleration_mm_s2,
                False,
            )
            check(back)
