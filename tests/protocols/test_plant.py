"""The plant protocol: the pull from a taught pose, on the simulated plant world and
against the fake xArm's manual mode; a taught pose outside the workspace moves nothing."""

from pathlib import Path

import pytest

from acquisition.reader import open_trial
from protocols import RunFault, plan_session, start_session
from protocols.builtin.plant import LIGHT_GRIP
from rig.errors import ConfigError
from rig.sim.wire.fake_xarm import FakeXArm
from tests.rig.test_xarm import HOME, _hosts, make_arm
from trajectories import Pose


def test_plant_trials_run_on_the_plant_world_from_the_taught_pose(tmp_path):
    run = start_session("plant", 2, seed=5, out=tmp_path)
    results = run.run()
    assert run.session.record.rig["sim"]["mount"] == "plant"
    assert {r.result for r in results} <= {"successful_pick", "failed_grasp"}
    taught = [e for e in run.session.journal.entries() if e["kind"] == "taught"]
    assert [e["trial"] for e in taught] == [1, 2]
    for r, entry in zip(results, taught, strict=True):
        trial = open_trial(Path(run.session.path) / r.file)
        meta = trial.metadata["trial"]
        start = [float(v) for v in meta["start_pose"].split(",")]
        assert start == pytest.approx(entry["pose"], abs=1e-6)
        assert [float(v) for v in meta["target_pose"].split(",")] == pytest.approx(
            entry["target"], abs=1e-6
        )
        kinds = {m.data["kind"] for m in trial.messages("/events")}
        assert "release_fired" not in kinds  # no string, no magnet


def test_a_taught_pose_whose_pull_leaves_the_workspace_moves_nothing(tmp_path):
    run = start_session("plant", 1, seed=5, out=tmp_path)
    arm = run.rig.arm
    moves, taught = [], []
    real_move, real_pose, real_free = type(arm).move, type(arm).pose, type(arm).free_drive

    def free_drive(on):  # the operator guides the arm to 130 mm: a 180 mm pull leaves the box
        taught.append(on)
        real_free(arm, on)

    arm.free_drive = free_drive
    arm.pose = lambda: Pose(130.0, 0.0, 250.0, 180.0, 0.0, 0.0) if taught else real_pose(arm)
    arm.move = lambda t: (moves.append(t) if taught else None, real_move(arm, t))
    with pytest.raises(RunFault, match="pose taught for trial 1"):
        run.run()
    assert not moves and not list(Path(run.session.path).glob("trial-*"))
    stopped = [e for e in run.session.journal.entries() if e["kind"] == "session_stopped"]
    assert "pose taught for trial 1" in stopped[0]["reason"]
    assert "refusing to move" in stopped[0]["reason"]


def test_free_drive_is_the_xarms_manual_mode_and_a_hand_moved_pose_is_read_back():
    with FakeXArm(next(_hosts)) as fake:
        arm = make_arm(fake, home=HOME, control_port=fake.control_port)
        arm.connect()
        try:
            arm.free_drive(True)
            assert fake.mode == 2
            fake.guide((300.0, 20.0, 240.0, 180.0, 0.0, 0.0))
            arm.free_drive(False)
            assert fake.mode == 0 and fake.state == 2  # position mode, ready to move
            pose = arm.pose()
            assert pose.as_list()[:3] == pytest.approx([300.0, 20.0, 240.0], abs=0.01)
            with pytest.raises(RuntimeError, match="manual mode"):
                fake.guide((310.0, 0.0, 240.0, 180.0, 0.0, 0.0))  # not in manual mode now
        finally:
            arm.close()


def test_plant_mixed_closes_most_trials_at_a_light_grip_and_those_lose_the_fruit(tmp_path):
    run = start_session("plant-mixed", 6, seed=8200, out=tmp_path)
    results = run.run()
    planned = run.session.record.schedule
    grips = [t.grip_fraction for t in planned]
    assert sorted(grips) == [LIGHT_GRIP] * 4 + [1.0] * 2  # two thirds, drawn per trial
    assert [t.grip for t in plan_session("plant-mixed", 6, seed=8200).trials] == grips
    # the grips come from a stream of their own: the pulls and fruit are a plant session's
    plain = plan_session("plant", 6, seed=8200).trials
    assert [(t.pull, t.specimen, t.grip) for t in plain] == [
        (t.pull, t.specimen, None) for t in plan_session("plant-mixed", 6, seed=8200).trials
    ]
    journal = [e for e in run.session.journal.entries() if e["kind"] == "grip"]
    assert [(e["trial"], e["fraction"]) for e in journal] == list(enumerate(grips, start=1))
    for r, grip in zip(results, grips, strict=True):
        trial = open_trial(Path(run.session.path) / r.file)
        closed = [m.data for m in trial.messages("/events") if m.data["kind"] == "gripper_closed"]
        assert closed[0]["detail"]["grip_fraction"] == grip
        grip_n = max(m.data["normal_force_n"] for m in trial.messages("/sim/truth"))
        # at the working pressure the grip beats the pedicel; at the light grip, it did not
        assert r.result == ("successful_pick" if grip == 1.0 else "failed_grasp"), (grip, grip_n)


def test_plant_mixed_refuses_a_rig_without_a_pressure_regulator(tmp_path):
    rig = Path(__file__).parents[2] / "rig" / "rigs" / "sim-mixed.toml"
    with pytest.raises(ConfigError, match=r"add an \[outputs.pressure\] table"):
        start_session("plant-mixed", 2, seed=1, rig=rig, out=tmp_path)
    assert not list(tmp_path.iterdir())  # refused before a session folder was made


def test_a_protocol_with_a_light_grip_outside_what_a_regulator_means_is_refused():
    from protocols.builtin.plant import plant_trial
    from protocols.spec import TrialSpec

    with pytest.raises(ValueError, match="light_grip_share is a share"):
        TrialSpec("odd", "", plant_trial, light_grip_share=1.5, light_grip_fraction=0.4)
    with pytest.raises(ValueError, match="a light grip is a fraction"):
        TrialSpec("odd", "", plant_trial, light_grip_share=0.5, light_grip_fraction=1.2)
    assert not TrialSpec("plain", "", plant_trial).draws_grip
