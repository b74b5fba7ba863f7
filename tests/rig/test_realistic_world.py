"""The realistic simulated world: physics with the rig's ambiguity, devices that copy no label.

Most tests drive `SimWorld` and the twins directly for a few simulated seconds; the
labeller's cases record the short sessions that hold them.
"""

import ast
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from datasets.camera_features import CameraConfig, frame_features
from protocols import start_session
from rig.config import RigFile, load_rig, parse_rig
from rig.sim.physics.specimen import draw_specimens
from rig.sim.physics.world import SimWorld
from rig.sim.twins.board import SimSensorBoard
from rig.sim.twins.fsr import Fsr, PinDeadband
from trajectories import plan_line, pull_target
from trajectories.profile import Trajectory

TWINS = Path(__file__).parents[2] / "rig" / "sim" / "twins"
# the grasp's own state and the variables the labels are made of
TRUTH_NAMES = {
    "in_grasp",
    "anchored",
    "state",
    "u_mm",
    "u_speed_mm_s",
    "sliding",
    "turning",
    "released_at_ns",
    "snaps",
    "slip_speed_mm_s",
}
REALISTIC_DEVICES = (
    "board_signals.py",
    "imu.py",
    "fsr.py",
    "ir.py",
    "camera_real.py",
    "camera_frames.py",
    "scene.py",
    "latency.py",
)


@pytest.mark.parametrize("module", REALISTIC_DEVICES)
def test_no_realistic_device_reads_the_grasp_state_or_a_label_variable(module):
    tree = ast.parse((TWINS / module).read_text())
    read = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    read |= {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    assert not read & TRUTH_NAMES, f"{module} reads {sorted(read & TRUTH_NAMES)}"


def _config(extra: str = ""):
    config, _ = load_rig(None)
    if extra:
        from importlib import resources

        text = resources.files("rig").joinpath("rigs/sim.toml").read_text() + extra
        config = parse_rig(text, "test")
    return config


def _tomato(config, **changes):
    t = draw_specimens(np.random.default_rng(5), config.sim, 1)[0]
    return dataclasses.replace(t, **changes)


def _pull(world: SimWorld, dx: float = -120.0, speed: float = 20.0) -> Trajectory:
    home = world.config.motion.home.to_pose()
    from trajectories import PullParameters

    target = pull_target(home, PullParameters(dx, 0.0, 0.0, speed, 200.0))
    return plan_line(home, target, speed, 200.0)


def _run(world: SimWorld, seconds: float, every=None):
    """Advance `seconds`, calling `every(world)` each millisecond; returns what it gave."""
    out = []
    end = world.t_ns + int(seconds * 1e9)
    while world.t_ns < end:
        world.advance_to(world.t_ns + 1_000_000)
        if every is not None:
            out.append(every(world))
    return out


def _grasped(config, tomato, mount="fixed", seed=1):
    world = SimWorld(config, seed)
    world.seat_on(tomato, mount, 1)
    world.valve_on = True
    _run(world, 0.6)
    return world


def test_the_pads_creep_before_the_skin_slides_and_slips_arrest_as_well_as_fail():
    config = _config()
    tomatoes = draw_specimens(np.random.default_rng(22), config.sim, 12)
    arrested = failed = crept = 0
    for tomato in tomatoes:
        world = _grasped(config, tomato)
        world.start_motion(_pull(world))
        trace = _run(world, 7.0, lambda w: (w.grasp.state, w.grasp.contact_pos_mm, w.grasp.u_mm))
        states = [s for s, _, _ in trace]
        if "slip" not in states:
            continue
        first = states.index("slip")
        # before the first slip the fruit had moved in the fingers (the pads' shear and
        # the skin's creep) while the skin itself had barely slid
        _, pos, slid = trace[first - 1]
        crept += pos - trace[0][1] > 0.3 and slid < 0.3
        pairs = list(zip(states, states[1:], strict=False))
        arrested += any(a == "slip" and b == "no_slip" for a, b in pairs)
        failed += "failed_grasp" in states
    assert crept >= 6
    # most slips on the fixed point run to failure; some arrest on a grippier patch
    assert arrested >= 1 and failed >= 6


def test_a_misaligned_calyx_turns_the_fruit_in_the_grasp_without_a_slip():
    config = _config()
    tomato = _tomato(config, calyx_misalignment_deg=40.0, grip_force_n=2.8, static_friction=1.3)
    world = _grasped(config, tomato)
    psi0 = world.grasp.psi
    world.start_motion(_pull(world, dx=-60.0))
    trace = _run(world, 1.5, lambda w: (w.grasp.psi, w.grasp.state))
    turned = [abs(p - psi0) for p, s in trace if s == "no_slip"]
    assert max(turned) > math.radians(5)


def test_a_plant_gives_way_at_its_abscission_joint_and_its_truss_swings():
    config = _config()
    tomato = _tomato(
        config,
        grip_force_n=2.8,
        static_friction=1.3,
        abscission_force_n=1.2,
        truss_stiffness_n_per_mm=0.05,
    )
    world = _grasped(config, tomato, mount="plant")
    world.start_motion(_pull(world))
    trace = _run(
        world, 5.0, lambda w: (w.grasp.state, w.grasp.tension_n, w.grasp.truss.position[0])
    )
    states = [s for s, _, _ in trace]
    assert "successful_pick" in states
    broke = states.index("successful_pick")
    peak = max(t for _, t, _ in trace[:broke])
    assert 1.2 * (1 - config.sim.plant.angle_weakening) <= peak <= 1.2 * 1.05
    # after the break the truss springs back and overshoots: it swings
    x = np.array([p for _, _, p in trace[broke:]])
    rest = world.grasp.truss.rest[0]
    assert (np.diff(np.sign(x - rest)) != 0).sum() >= 2


def test_a_grip_below_what_bends_the_fingers_to_the_fruit_never_holds_it():
    config = _config()
    small = _tomato(config, diameter_mm=22.0)  # the fingers bend far to reach it
    world = SimWorld(config, 1)
    world.seat_on(small, "plant", 1)
    touch = world.grasp.touch_pressure
    assert 0.33 < touch < 0.36  # (45 − 22) / (2 × 55) rad of a 0.6 rad free bend
    world.pressure_setting = touch - 0.05
    world.valve_on = True
    _run(world, 1.5)  # the pressure, and the fingers behind it, settle
    assert world.grasp.normal_n == 0.0 and world.grasp.state == "no_slip"
    # the fingers stop short of it, closed no further than that pressure bends them
    bent = 0.6 * world.hand.pressure
    assert bent < 0.6 * touch and max(world.hand.phi) == pytest.approx(bent, rel=0.01)
    world.start_motion(_pull(world))
    trace = _run(world, 0.5, lambda w: (w.grasp.state, w.grasp.tension_n))
    # the arm moves off without it at once; it drops onto its pedicel, which is not
    # pulled anywhere near its abscission force (the old world carried it to a pick)
    assert trace[1][0] == "failed_grasp"
    assert {s for s, _ in trace} == {"failed_grasp"}
    assert max(t for _, t in trace) < 0.5 * small.abscission_force_n


def test_at_a_light_setting_only_the_pressure_beyond_the_touch_presses_on_the_fruit():
    config = _config()
    tomato = _tomato(config, diameter_mm=30.0)
    full = _grasped(config, tomato)
    light = SimWorld(config, 1)
    light.seat_on(tomato, "fixed", 1)
    light.pressure_setting = 0.4
    light.valve_on = True
    _run(light, 0.6)
    touch = full.grasp.touch_pressure  # the fingers reach a 30 mm fruit at 0.23
    # only the pressure beyond the touch presses on the fruit
    expected = (light.hand.pressure - touch) / (full.hand.pressure - touch)
    assert light.grasp.normal_n / full.grasp.normal_n == pytest.approx(expected, rel=0.05)
    assert light.grasp.normal_n < 0.25 * full.grasp.normal_n  # not the 0.4 of it


def test_a_fruit_that_leaves_the_fingers_falls_away_over_tens_of_milliseconds():
    config = _config()
    tomato = _tomato(config, grip_force_n=1.0, static_friction=0.9)
    world = _grasped(config, tomato)
    board = SimSensorBoard(world)
    world.start_motion(_pull(world))
    ir = []

    def sample(w):
        return board.raw_counts(w.t_ns)[1][0], w.grasp.free_pos is None

    trace = _run(world, 6.0, sample)
    left = next(i for i, (_, held) in enumerate(trace) if not held)
    ir = np.array([v for v, _ in trace])
    before, after = ir[left - 5], ir[left + 150]
    # not a one-sample jump: 5 ms after leaving, the IR is still well above empty
    assert ir[left + 5] - after > 0.3 * (before - after)
    assert after < before


def test_imu_offsets_belong_to_the_board_not_to_the_session():
    config = _config()
    a = SimSensorBoard(SimWorld(config, 1))
    b = SimSensorBoard(SimWorld(config, 2))
    other = _config("\n[sim]\nrig_seed = 7\n")
    c = SimSensorBoard(SimWorld(other, 1))
    pa, pb, pc = (x._signals.imu_parts for x in (a, b, c))
    assert np.array_equal(pa.offsets(25.0), pb.offsets(25.0))
    assert not np.array_equal(pa.offsets(25.0), pc.offsets(25.0))
    # the data sheet's tolerance: ±50 mg on x, y and ±80 mg on z at ±4 g (8192 LSB/g)
    assert np.abs(pa.accel_offset[:, :2]).max() <= 50e-3 * 8192
    assert np.abs(pa.accel_offset[:, 2]).max() <= 80e-3 * 8192
    # and they move with the board's temperature
    assert not np.array_equal(pa.offsets(25.0), pa.offsets(30.0))


def test_an_fsr_reads_higher_unloading_and_creeps_under_a_held_load():
    fsr = Fsr(6000.0, 0.15, hysteresis=0.10, drift=0.04)
    dt = 1 / 150
    up = [fsr.counts(f, dt) for f in np.linspace(0.2, 3.0, 150)]
    held = [fsr.counts(3.0, dt) for _ in range(1500)]
    down = [fsr.counts(f, dt) for f in np.linspace(3.0, 0.2, 150)]
    assert held[-1] > held[0]  # creep
    i = 75  # the same force on the way up and on the way down
    assert down[150 - 1 - i] > up[i]
    pins = PinDeadband(0.2)
    assert pins(0.1) == 0.0  # the halves do not move for a small force
    assert pins(1.0) == pytest.approx(0.8)


def test_board_frames_reach_the_host_in_usb_bursts_and_camera_frames_late():
    from rig.sim.twins.latency import CameraDelays, UsbBursts

    sim = _config().sim
    usb = UsbBursts(sim.streams, 3)
    stamps = [usb(int(k * 1e9 / 150)) for k in range(300)]
    log = np.array([s[0] for s in stamps])
    pub = np.array([s[1] for s in stamps])
    assert np.all(pub >= log - 3_100_000)  # received after capture (less the fit's bias)
    arrivals = np.round((pub - usb.phase_ns) / usb.flush_ns)
    assert len(np.unique(arrivals)) < len(arrivals)  # some frames arrive together
    cam = CameraDelays(sim.camera, np.random.default_rng(0), 3)
    log, pub = cam(1_000_000_000)
    assert 20e6 <= log - 1e9 <= 45e6 and pub > log


def test_the_camera_sees_the_fruit_and_every_frame_differs():
    from rig.sim.twins.camera import SimCamera

    config = _config()
    world = _grasped(config, _tomato(config, hue=3.0))
    camera = SimCamera(world, 320, 180)
    frames = []
    camera.connect()
    camera.subscribe(lambda s: frames.append(s))
    try:
        _run(world, 0.5)
    finally:
        camera.close()
    jpegs = [f.payload.jpeg for f in frames]
    assert len(jpegs) >= 10
    assert len(set(jpegs)) == len(jpegs)
    import cv2

    images = [cv2.imdecode(np.frombuffer(j, np.uint8), cv2.IMREAD_COLOR) for j in jpegs[-8:]]
    img = images[-1]
    # the sensor noise is fresh across the whole view, not only where the fruit is: a
    # segment outside the fruit's carries one of four noise draws of its view, so a pixel
    # of it differs from the last frame's in about 0.6 of the pairs (0.8 where the draws
    # differ), and in none if the noise held still
    changed = [np.any(a != b, axis=2) for a, b in zip(images[:-1], images[1:], strict=True)]
    assert np.mean([c.mean() for c in changed]) > 0.5
    left = [c[:, :40].mean() for c in changed]  # the left finger and the background behind
    assert np.mean(left) > 0.5 and min(left) > 0.3, left
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    red = cv2.inRange(hsv, (0, 100, 50), (10, 255, 255)) | cv2.inRange(
        hsv, (170, 100, 50), (180, 255, 255)
    )
    assert 0.02 < np.count_nonzero(red) / red.size < 0.6


def test_the_dataset_s_segmentation_finds_the_fruit_across_the_world_s_colours():
    from rig.sim.twins.camera import SimCamera

    config = _config()
    # deep red (-4, i.e. 176), ripe red and the world's most orange-red fruit (12)
    for hue in (-4.0, 5.0, 12.0):
        world = _grasped(config, _tomato(config, hue=hue))
        camera = SimCamera(world, 1280, 720)
        frames: list = []
        camera.connect()
        camera.subscribe(frames.append)
        try:
            _run(world, 0.3)
        finally:
            camera.close()
        jpeg = frames[-1].payload.jpeg
        found, _ = frame_features(jpeg, CameraConfig())
        wide, _ = frame_features(jpeg, CameraConfig(hue_ranges=((0, 40), (150, 180))))
        # the fruit fills about a sixth of the view: the default range finds nearly all of
        # what a range far wider than any tomato's finds (hue 0-10 found 1280 pixels of
        # red clutter for the orange-red one, its centre of mass 400 px off the fruit's)
        assert wide[2] > 0.12 * 1280 * 720
        assert found[2] > 0.95 * wide[2], hue
        assert abs(found[0] - wide[0]) < 5 and abs(found[1] - wide[1]) < 5, hue


def test_the_labeller_agrees_with_the_truth_on_a_realistic_mixed_session(tmp_path):
    """A short session holding both endings (`mount = "mixed"`), labelled and scored."""
    from importlib import resources

    from datasets.labelling import label_session
    from datasets.score import SessionScore

    text = resources.files("rig").joinpath("rigs/sim-mixed.toml").read_text()
    text += "\n[pull]\ndx_mm = -120.0\n"
    rig = RigFile(parse_rig(text, "mixed test rig"), "mixed test rig", text)
    prepared = start_session("pick", 4, rig=rig, seed=31, out=tmp_path)
    prepared.run()
    scores = SessionScore([r.score for r in label_session(prepared.session.path, score=True)])
    assert {s.true_outcome for s in scores.trials} == {"failed_grasp", "successful_pick"}
    assert scores.outcome_mismatches == 0
    assert scores.agreement >= 0.95


def test_a_fruit_that_slid_out_of_the_pads_before_the_load_cell_fell_is_a_failed_grasp(tmp_path):
    """Seed 9202's fifth trial, on a fixed point: the fruit slides until the tactile FSR
    reads nothing, then the load cell falls. The IR still reads tens of counts with no
    fruit (ambient light), which once passed for "still held": a plant's separation."""
    from importlib import resources

    from datasets.labelling import label_session

    text = resources.files("rig").joinpath("rigs/sim-mixed.toml").read_text()
    rig = RigFile(parse_rig(text, "mixed test rig"), "mixed test rig", text)
    prepared = start_session("pick", 5, rig=rig, seed=9202, out=tmp_path)
    prepared.run()
    fifth = label_session(prepared.session.path, score=True)[4].score
    assert fifth.trial == 5
    assert fifth.true_outcome == "failed_grasp" and fifth.outcome == "failed_grasp"
    assert fifth.agreement >= 0.98


def test_a_release_pressed_as_the_fruit_slides_out_is_a_failed_grasp(tmp_path):
    """Seed 138's third trial, on the magnet: the operator presses release 2.2 ms before
    the sliding fruit leaves the fingers, so the load cell falls at the release whichever
    happened. The IR goes on falling as the fruit moves away, which a held fruit's does
    not; the labeller once called such a trial (then seed 134's first) a successful pick."""
    from datasets.labelling import label_session
    from datasets.score import truth_events
    from datasets.trialdata import read_trial

    prepared = start_session("pick", 4, seed=138, out=tmp_path)  # 4: the specimens n draws
    prepared.run()
    trial = read_trial(prepared.session.path / "trial-0003.mcap", truth=True)
    (released,) = trial.event_times("release_fired")
    left = truth_events(trial)["failure_ns"]
    assert left is not None and abs(released - left) < 20_000_000  # the case, still
    third = label_session(prepared.session.path, score=True)[2].score
    assert third.true_outcome == "failed_grasp" and third.outcome == "failed_grasp"
    assert third.agreement >= 0.95


def test_a_slow_slide_under_a_steady_load_is_labelled_slip_throughout(tmp_path):
    """Seed 9700's first trial: the fruit slides for a second, fast at first, then slower
    than the pads' give under a rising load moves the IR, then fast again as it leaves.
    Judged by the IR's rate alone (v4) the slow middle was no slip, a third of the slide;
    allowing for how fast the load rises (v5), the IR falls faster than the pads' give
    explains, and it is slip."""
    from datasets.autolabel import propose
    from datasets.score import score_trial, truth_events
    from datasets.trialdata import read_trial

    prepared = start_session("mixed", 1, seed=9700, out=tmp_path)
    prepared.run()
    trial = read_trial(prepared.session.path / "trial-0001.mcap", truth=True)
    ((slip_start, slip_end),) = truth_events(trial)["slips"]
    assert slip_end - slip_start > 800_000_000  # the case, still: one long slide
    labels = propose(trial, "test")
    covered = sum(max(0, min(b, slip_end) - max(a, slip_start)) for a, b in labels.slips)
    assert covered >= 0.9 * (slip_end - slip_start)
    assert score_trial(trial, labels).agreement >= 0.99


def test_a_trial_whose_fingers_never_reached_the_fruit_is_a_failed_grasp(tmp_path, monkeypatch):
    """The regulator at 0.1 of the working pressure, below the touch of any fruit: the arm
    moves off without it, the load cell never carries and the IR falls only to its
    ambient floor (about 26 counts from 171). The labeller (v5) waited for a tenth of the
    whole reading and called every such trial no slip throughout."""
    from datasets.labelling import label_session
    from protocols import sessions
    from protocols.builtin.pulls import MIXED
    from protocols.registry import RegisteredProtocol

    spec = dataclasses.replace(
        MIXED, name="mixed-light", light_grip_share=1.0, light_grip_fraction=0.1
    )
    monkeypatch.setattr(
        sessions, "get_protocol", lambda name: RegisteredProtocol(spec, "tests", "0", "tests")
    )
    prepared = start_session("mixed-light", 2, seed=4242, out=tmp_path)
    results = prepared.run()
    assert [r.result for r in results] == ["failed_grasp", "failed_grasp"]
    for labelled in label_session(prepared.session.path, score=True):
        score = labelled.score
        assert score.true_outcome == "failed_grasp" and score.outcome == "failed_grasp"
        assert score.failure_error_s is not None and score.failure_error_s <= 0.020
        assert score.agreement >= 0.99


def test_a_release_just_after_a_fast_slide_that_the_fingers_stopped_is_a_pick(tmp_path):
    """Seed 7003's trial 30 (the study's training session): the fruit slides fast for
    the last 40 ms before the operator's release and stays where the slide left it. Its
    IR falls from 165 to 110 counts, below 0.8 of its level just before the drop, which
    v6 took for a fruit moving away (a failed grasp); the tactile FSR keeps its 672
    counts, which a fruit that left the fingers would have taken with it."""
    from datasets.autolabel import propose
    from datasets.score import score_trial, truth_events
    from datasets.trialdata import read_trial
    from protocols import RunStopped
    from protocols.updates import TrialFinished

    prepared = start_session("mixed", 50, seed=7003, out=tmp_path)

    def stop_after_trial_30(update):
        if isinstance(update, TrialFinished) and update.trial == 30:
            prepared.runner.request_stop("the test has its trial")

    with pytest.raises(RunStopped):
        prepared.run(observers=(stop_after_trial_30,))
    trial = read_trial(prepared.session.path / "trial-0030.mcap", truth=True)
    truth = truth_events(trial)
    (release,) = trial.event_times("release_fired")
    slip_start, slip_end = truth["slips"][-1]
    # the case, still: a pick whose last slip runs into the release and stops soon after
    assert truth["outcome"] == "successful_pick"
    assert slip_start < release < slip_end < release + 20_000_000
    score = score_trial(trial, propose(trial, "test"))
    assert score.outcome == "successful_pick"
    assert score.agreement >= 0.95


def test_a_trial_opens_on_unloaded_fsrs_though_the_last_one_ended_holding_the_fruit(tmp_path):
    """Nothing samples the board between trials; its silicone and FSRs relax all the same.
    Seed 4242's first trial ends with the fruit in the fingers (678 counts of tactile); the
    second used to open on that reading and fall from it over 0.1 s, before its own
    fingers had even closed, with the FSR's hysteresis memory of the last trial's load."""
    from datasets.trialdata import read_trial

    prepared = start_session("mixed", 2, seed=4242, out=tmp_path)
    prepared.run()
    first, second = (read_trial(p) for p in prepared.session.trial_files())
    assert first.board["tactile"][-1] > 300  # the case: the last trial ended loaded
    for trial in (first, second):  # 50 ms: the fingers touch the fruit 70 ms in
        assert trial.board["tactile"][:8].max() <= 5


def test_a_trial_opens_on_a_settled_exposure_and_balance_whatever_the_last_one_saw(tmp_path):
    """Nobody records the camera between trials, but its auto-exposure and white balance
    go on adapting. Seed 4242's second trial is a pick and its third follows a failed
    grasp; the trials used to open on the last one's final gain and balance (the first on
    the camera's power-up gain), so the same background read 62–70 in luma and 125–129
    in Cr at the first frame of the three trials."""
    import cv2

    from datasets.trialdata import read_trial

    prepared = start_session("mixed", 3, seed=4242, out=tmp_path)
    prepared.run()
    trials = [read_trial(p) for p in prepared.session.trial_files()]
    assert [t.outcome["result"] for t in trials] == [
        "failed_grasp",
        "successful_pick",
        "failed_grasp",
    ]
    stand = []  # the stand above the fingers: neither the fruit nor the fingers cover it
    for t in trials:
        img = cv2.imdecode(np.frombuffer(t.jpegs[0], np.uint8), cv2.IMREAD_COLOR)
        stand.append(cv2.cvtColor(img, cv2.COLOR_BGR2YCrCb)[20:120, 560:720].mean(axis=(0, 1)))
    spread = np.ptp(np.array(stand), axis=0)
    assert np.all(spread < 0.5), f"luma, Cr, Cb of the stand at each trial's opening: {stand}"


def test_a_fruit_seated_off_the_fingers_centre_line_moves_in_the_view_and_on_the_tactile():
    from rig.sim.twins.camera import SimCamera

    config = _config()
    tactile, com_row = {}, {}
    for height in (-1.5, 0.0, 1.5):
        # the same fruit on the fingers' centre line, or a millimetre and a half above or
        # below it: the tactile FSR sits on the centre line, the camera 11 mm below it
        world = _grasped(config, _tomato(config, seat_height_mm=height, hue=5.0))
        board = SimSensorBoard(world)
        camera = SimCamera(world, 1280, 720)
        frames: list = []
        camera.connect()
        camera.subscribe(frames.append)
        try:
            counts = _run(world, 0.3, lambda w, b=board: b.raw_counts(w.t_ns)[1][2])
        finally:
            camera.close()
        tactile[height] = float(np.median(counts[-100:]))
        com_row[height] = frame_features(frames[-1].payload.jpeg, CameraConfig())[0][1]
    # 620 px of focal length at 720 rows, the fruit 42 mm ahead: 14.8 px per mm by the
    # pinhole (22 px for 1.5 mm; up is -y), less where the fingers and the frame's edge cut
    # the blob
    assert 12.0 < com_row[-1.5] - com_row[0.0] < 24.0
    assert 12.0 < com_row[0.0] - com_row[1.5] < 24.0
    # the contact patch moves off the 5 mm sensor either way, a little: it spreads over
    # 4-5 mm, and the divider's counts flatten towards the top of their range
    assert tactile[1.5] < tactile[0.0] - 5 and tactile[-1.5] < tactile[0.0] - 5
    assert min(tactile[1.5], tactile[-1.5]) > 0.9 * tactile[0.0]
