"""The `mixed` protocol: each trial's mount drawn from the seed, recorded, and obeyed.

One session then holds slips on the fixed point and picks on the magnet, so a dataset
split by session is not split by protocol.
"""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from acquisition import open_session, open_trial
from datasets.trialdata import read_trial
from protocols import plan_session, start_session
from protocols.builtin import pull_trial
from protocols.builtin.plant import LIGHT_GRIP
from protocols.context import TrialContext
from rig.config import RigFile, read_rig
from rig.errors import ConfigError
from rig_suite.cli import main


def _mounts(schedule):
    return [t.mount for t in schedule.trials]


def test_the_schedule_draws_half_the_mounts_from_the_seed_and_keeps_the_pulls():
    first, again = plan_session("mixed", 10, seed=5), plan_session("mixed", 10, seed=5)
    assert _mounts(first) == _mounts(again)
    assert first.as_record() == again.as_record()
    assert sorted(_mounts(first)) == ["fixed_point"] * 5 + ["magnet"] * 5
    # another seed, another order (seeds 5 and 6 differ; checked, not assumed)
    assert _mounts(plan_session("mixed", 10, seed=6)) != _mounts(first)
    # the mounts have a stream of their own: the pulls are the slip protocol's
    slip = plan_session("slip", 10, seed=5)
    assert [t.pull for t in first.trials] == [t.pull for t in slip.trials]
    assert _mounts(slip) == [None] * 10  # one mount for every trial: nothing drawn


def test_rig_run_mixed_records_slips_and_picks_and_releases_only_on_the_magnet(tmp_path):
    code = main(["run", "--protocol", "mixed", "--n", "4", "--seed", "11", "--out", str(tmp_path)])
    assert code == 0
    (path,) = tmp_path.iterdir()
    session = open_session(path)
    mounts = [t.mount for t in session.record.schedule]
    assert sorted(mounts) == ["fixed_point", "fixed_point", "magnet", "magnet"]
    on_disk = json.loads((path / "session.json").read_text())
    assert [t["mount"] for t in on_disk["schedule"]] == mounts
    results, released = [], set()
    for f, mount in zip(session.trial_files(), mounts, strict=True):
        trial = open_trial(f)
        meta = trial.metadata["trial"]
        assert meta["mount"] == mount
        results.append(trial.metadata["outcome"]["result"])
        if any(m.data["kind"] == "release_fired" for m in trial.messages("/events")):
            released.add(int(meta["trial"]))
    magnet = {i for i, m in enumerate(mounts, start=1) if m == "magnet"}
    assert released == magnet
    assert {r for r, m in zip(results, mounts, strict=True) if m == "magnet"} == {
        "successful_pick"
    }
    assert "failed_grasp" in {r for r, m in zip(results, mounts, strict=True) if m != "magnet"}


def _firing_plan(trial: TrialContext) -> None:
    """The pull trial, with the plan itself pressing the release a moment into the pull."""
    trial.seat()
    with trial.recording():
        trial.close_gripper()
        trial.start_pull()
        trial.wait(0.2)
        trial.fire_release()
        trial.finish_pull()
        trial.post_roll()
    trial.open_gripper()
    trial.return_home()


def test_the_runner_refuses_the_release_in_a_fixed_point_trial(tmp_path):
    prepared = start_session("mixed", 2, seed=3, out=tmp_path)
    runner = prepared.runner
    assert runner.spec.plan is pull_trial
    runner.spec = dataclasses.replace(runner.spec, plan=_firing_plan)
    prepared.run()
    for f, planned in zip(prepared.session.trial_files(), prepared.schedule.trials, strict=True):
        events = [m.data for m in open_trial(f).messages("/events")]
        by_plan = [e for e in events if e["source"] == "plan"]
        assert len(by_plan) == 1
        if planned.mount == "magnet":
            assert by_plan[0]["kind"] == "release_fired"
        else:
            assert by_plan[0]["kind"] == "release_refused"
            assert "fixed point" in by_plan[0]["detail"]["reason"]
            assert not [e for e in events if e["kind"] == "release_fired"]


@pytest.mark.parametrize("mount", ["mixed", "plant"])
def test_a_world_mount_that_would_override_the_drawn_one_is_refused(mount):
    rig = read_rig(None)
    sim = rig.config.sim.model_copy(update={"mount": mount})
    rig = RigFile(rig.config.model_copy(update={"sim": sim}), rig.source, rig.text)
    with pytest.raises(ConfigError, match='mount = "protocol"'):
        plan_session("mixed", 4, rig=rig, seed=1)
    plan_session("slip", 4, rig=rig, seed=1)  # a single-mount protocol still takes it


def test_mixed_grips_closes_a_fifth_of_its_trials_at_the_plant_s_light_grip(tmp_path):
    grips = plan_session("mixed-grips", 10, seed=5)
    mixed = plan_session("mixed", 10, seed=5)
    # the same pulls, fruit and mounts as `mixed`; the grips on a stream of their own
    assert [(t.pull, t.specimen, t.mount) for t in grips.trials] == [
        (t.pull, t.specimen, t.mount) for t in mixed.trials
    ]
    assert sorted(t.grip for t in grips.trials) == [LIGHT_GRIP] * 2 + [1.0] * 8
    assert [t.grip for t in mixed.trials] == [None] * 10

    # seed 1: trial 3 on the fixed point at the working pressure, trial 4 there at 0.4
    run = start_session("mixed-grips", 5, seed=1, out=tmp_path)
    results = run.run()
    planned = [(t.mount, t.grip_fraction) for t in run.session.record.schedule]
    assert planned[2:4] == [("fixed_point", 1.0), ("fixed_point", LIGHT_GRIP)]
    tail = {}
    for r, (_, grip) in zip(results, planned, strict=True):
        path = Path(run.session.path) / r.file
        events = [m.data for m in open_trial(path).messages("/events")]
        closed = [e for e in events if e["kind"] == "gripper_closed"]
        assert closed[0]["detail"]["grip_fraction"] == grip
        tension = read_trial(path).board["tension"]
        # from a second after the pull's peak to the end of the recording
        after = tension[int(np.argmax(tension)) + 150 :]
        tail[r.index] = (r.result, float(np.median(after)), float(np.mean(after > 200)))
    # why the lab set needs them: both lose the fruit, but at the light grip the empty
    # fingers stop short of each other, nothing knocks the tension sensor's pins free and
    # it goes on reading a load (most of the rest of the trial, here until the pull's
    # end); at the working pressure the fingertips meet and it reads nothing
    assert tail[3][0] == tail[4][0] == "failed_grasp"
    assert tail[3][1] < 10 and tail[3][2] == 0.0, tail
    assert tail[4][1] > 200 and tail[4][2] > 0.6, tail
