"""The live grasp state in the loop: corrective actions, and a classifier that fails or lags.

The classifiers here are scripted stand-ins (`protocols.live.GraspClassifier`); the real
one, and its agreement with offline prediction, is tested in tests/analysis/test_online.py.
"""

import threading
from pathlib import Path

import pytest

from acquisition.reader import open_trial
from protocols import start_session
from rig.config import RigFile, read_rig

CLASSES = ("no_slip", "slip", "failed_grasp", "successful_pick")


class Scripted:
    """Says `state` from the `at`-th /board sample of each trial on, no_slip before."""

    name = "scripted"
    classes = CLASSES
    topics = ()

    def __init__(self, state: str | None, at: int = 300, until: int | None = None) -> None:
        self.code = CLASSES.index(state) if state else 0
        self.at, self.until = at, until
        self.n = 0

    def reset(self) -> None:
        self.n = 0

    def observe(self, sample) -> None:
        pass

    def classify(self, sample):
        self.n += 1
        on = self.n >= self.at and (self.until is None or self.n < self.until)
        code = self.code if on else 0
        p = [0.0] * 4
        p[code] = 0.9
        return code, code, p


class Failing(Scripted):
    def classify(self, sample):
        if self.n >= 40:
            raise ValueError("scripted failure")
        return super().classify(sample)


class Stuck(Scripted):
    """Blocks on its 10th sample until released: a classifier that lags for good."""

    def __init__(self) -> None:
        super().__init__(None)
        self.release = threading.Event()

    def classify(self, sample):
        if self.n == 10:
            self.release.wait(30)
        return super().classify(sample)


def _ideal():
    rig = read_rig(None)
    sim = rig.config.sim.model_copy(update={"profile": "ideal"})
    return RigFile(rig.config.model_copy(update={"sim": sim}), rig.source, rig.text)


def _run(tmp_path: Path, protocol: str, classifier, n: int = 1, seed: int = 4):
    run = start_session(protocol, n, rig=_ideal(), seed=seed, out=tmp_path, classifier=classifier)
    results = run.run()
    files = [Path(run.session.path) / r.file for r in results]
    return results, files


def _events(path: Path, kind: str) -> list[dict]:
    return [
        m.data for m in open_trial(path).messages("/events") if m.data["kind"] == kind
    ]


def test_a_slip_is_corrected_as_the_rig_file_allows_and_each_action_is_an_event(tmp_path):
    results, files = _run(tmp_path, "pick-assist", Scripted("slip", at=300, until=330))
    actions = _events(files[0], "corrective_action")
    assert [a["detail"]["action"] for a in actions] == ["back_off", "slow"]  # [correction]
    for a in actions:
        d = a["detail"]
        assert d["state"] == "slip" and d["probability"] == 0.9
        assert d["sample_seq"] >= 300 and d["latency_ms"] >= d["inference_ms"] >= 0
    slowed = _events(files[0], "pull_slowed")
    assert len(slowed) == 1
    assert slowed[0]["detail"]["speed_mm_s"] == pytest.approx(
        actions[1]["detail"]["speed_mm_s"], abs=1e-3
    )
    trial = open_trial(files[0])
    # the arm went back along the pull (+X) by the back-off before pulling on
    xs = [m.data["pose"][0] for m in trial.messages("/arm/state")]
    lowest, rise = xs[0], 0.0
    for x in xs:  # the largest move back after the lowest X so far: the back-off alone
        lowest = min(lowest, x)
        rise = max(rise, x - lowest)
    assert 2.5 <= rise <= 3.5  # [correction] back_off_mm = 3
    assert trial.topics["/grasp_state"] == trial.topics["/board"]
    assert results[0].status == "complete"


def test_a_successful_pick_stops_the_pull_at_once(tmp_path):
    results, files = _run(tmp_path, "pick-assist", Scripted("successful_pick", at=400))
    stops = _events(files[0], "corrective_action")
    assert [s["detail"]["action"] for s in stops] == ["stop"]
    assert stops[0]["detail"]["reason"] == "successful pick"
    assert not _events(files[0], "pull_finished")  # the planned pull never ran to its end


def test_a_failing_classifier_leaves_the_trial_uncorrected_and_counted(tmp_path):
    plain, _ = _run(tmp_path / "plain", "pick-assist", None)
    results, files = _run(tmp_path / "failing", "pick-assist", Failing("slip", at=100))
    assert results[0].result == plain[0].result  # went on as without a classifier
    assert not _events(files[0], "corrective_action")
    outcome = open_trial(files[0]).metadata["outcome"]
    assert outcome["classifier_faults"] == "1"
    assert "scripted failure" in outcome["classifier_fault"]
    assert "went on uncorrected" in outcome["qa_notes"]
    assert outcome["qa"] == "pass"


def test_a_lagging_classifier_never_holds_up_the_runner_and_its_drops_are_counted(tmp_path):
    stuck = Stuck()
    try:
        results, files = _run(tmp_path, "pick-assist", stuck)
    finally:
        stuck.release.set()
    assert results[0].status == "complete"
    outcome = open_trial(files[0]).metadata["outcome"]
    assert int(outcome["classifier_dropped"]) > 1000  # the queue filled, the board went on
    assert int(outcome["classifier_late"]) >= 1
    assert "dropped" in outcome["qa_notes"] and "lagged" in outcome["qa_notes"]
    assert not _events(files[0], "corrective_action")


def test_raise_grip_sets_the_regulator_on_a_slip_and_the_stop_after_the_trial_resets_it(
    tmp_path,
):
    rig = _ideal()
    correction = rig.config.correction.model_copy(
        update={"actions": ("raise_grip", "pause"), "raise_grip_fraction": 1.4, "pause_s": 0.1}
    )
    rig = RigFile(rig.config.model_copy(update={"correction": correction}), rig.source, rig.text)
    run = start_session(
        "pick-assist", 1, rig=rig, seed=4, out=tmp_path, classifier=Scripted("slip", 300, 330)
    )
    settings = []
    regulator = run.rig.pressure
    real = regulator.set_fraction
    regulator.set_fraction = lambda f: (settings.append(f), real(f))
    results = run.run()
    actions = _events(Path(run.session.path) / results[0].file, "corrective_action")
    assert [a["detail"]["action"] for a in actions] == ["raise_grip", "pause"]
    assert actions[0]["detail"]["fraction"] == 1.4
    assert settings[0] == 1.4 and settings[-1] == 1.0  # the safe setting on the way out
