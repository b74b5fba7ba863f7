"""The online classifier: the same decisions as offline prediction, sample for sample;
the forest's ONNX export against scikit-learn; `/grasp_state` in a recorded session."""

from pathlib import Path

import numpy as np
import pytest

from acquisition.reader import open_trial
from analysis import ForestConfig, LSTMConfig, fit, load_data, save
from analysis.errors import AnalysisError
from analysis.export import OnnxForest
from analysis.lstm import has_torch
from analysis.online import OnlineClassifier, load_online
from analysis.windows import fft_features
from datasets.build import BuildConfig, build_dataset
from datasets.labelling import label_session
from protocols import start_session
from rig.config import read_rig
from rig.samples import BoardReading, Sample
from tests.datasets_sessions import session

SENSORS = "imu+ir+tension+tactile"
FAST = ForestConfig(n_estimators=12, stride=3, seed=3)


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory):
    base = tmp_path_factory.getbasetemp()
    out = tmp_path_factory.mktemp("online") / "ds"
    sessions = [session(base, "slip"), session(base, "pick")]
    build_dataset(out, sessions, config=BuildConfig(seed=1, fractions=(0.5, 0.25, 0.25)))
    return out


@pytest.fixture(scope="module")
def data(dataset_dir):
    return load_data(dataset_dir)


@pytest.fixture(scope="module")
def forest_dir(data, tmp_path_factory):
    model = fit(data, SENSORS, "rf", ForestConfig(n_estimators=12, stride=3, seed=3, filter=5))
    return save(model, tmp_path_factory.mktemp("models") / "rf")


def _board_samples(path: Path) -> list[Sample]:
    return [
        Sample("/board", m.log_time_ns, m.publish_time_ns, BoardReading(**m.data))
        for m in open_trial(path).messages("/board")
    ]


def _trial_files(data, dataset_dir) -> dict[str, Path]:
    """Trial id -> its recorded file, from the dataset's manifest."""
    import json

    manifest = json.loads((Path(dataset_dir) / "manifest.json").read_text())
    return {s["trial_id"]: Path(s["file"]) for s in manifest["sources"]}


def _offline_by_time(model, data, split: str) -> dict[str, dict[int, int]]:
    """What the model predicts offline on each row of `split`: trial id -> {t_ns: class}."""
    s = data.split(split)
    y = model.predict(data.take(split, model.inputs), s.groups)
    frame_t = _row_times(data, split)
    out: dict[str, dict[int, int]] = {}
    for i, g in enumerate(s.groups):
        out.setdefault(s.trial_ids[g], {})[int(frame_t[i])] = int(y[i])
    return out


def _row_times(data, split: str) -> np.ndarray:
    import datasets

    return datasets.load(data.info["path"], splits=(split,))[split]["t_ns"].to_numpy()


def _online_on_file(classifier, path: Path) -> dict[int, int]:
    classifier.reset()
    return {s.log_time_ns: classifier.classify(s)[0] for s in _board_samples(path)}


def _assert_same(offline: dict[int, int], online: dict[int, int]) -> None:
    assert offline, "no rows to compare"
    missing = set(offline) - set(online)
    assert not missing, f"{len(missing)} dataset rows have no online decision"
    differ = [t for t in offline if offline[t] != online[t]]
    assert not differ, f"{len(differ)} of {len(offline)} samples decided differently"


def test_online_forest_decides_as_offline_prediction_on_recorded_trials(
    forest_dir, data, dataset_dir
):
    from analysis import load

    model = load(forest_dir)
    online = load_online(forest_dir)
    assert online.classes == tuple(model.classes)
    files = _trial_files(data, dataset_dir)
    for split in ("test", "val"):
        for trial_id, offline in _offline_by_time(model, data, split).items():
            _assert_same(offline, _online_on_file(online, files[trial_id]))


@pytest.mark.skipif(not has_torch(), reason="the LSTM needs the lstm extra (PyTorch)")
def test_online_lstm_decides_as_offline_prediction_on_recorded_trials(
    data, dataset_dir, tmp_path
):
    config = LSTMConfig(epochs=1, hidden=8, subsample=20, seed=1)
    model = fit(data, SENSORS, "lstm", config, validate=False)
    folder = save(model, tmp_path / "lstm")
    online = load_online(folder)
    files = _trial_files(data, dataset_dir)
    for trial_id, offline in _offline_by_time(model, data, "test").items():
        _assert_same(offline, _online_on_file(online, files[trial_id]))


def test_onnx_forest_matches_scikit_learn_on_a_test_split(data):
    """The paper's 100 trees: identical classes, probabilities within 1e-6."""
    model = fit(data, SENSORS, "rf", ForestConfig(n_estimators=100, stride=3, seed=5))
    p = len(model.periodic)
    test = data.split("test")
    Xn = model.scaler.apply(data.take("test", model.inputs))
    X = fft_features(Xn[:, :p], Xn[:, p:], test.groups, model.config.window)
    forest = model.estimator
    exported = OnnxForest(forest, X.shape[1])
    want = forest.predict_proba(X)
    got = exported.predict_proba(X)
    assert np.max(np.abs(got - want)) <= 1e-6
    assert np.array_equal(forest.classes_[got.argmax(axis=1)], forest.predict(X))
    # one row at a time, as the online classifier calls it
    rows = range(0, len(X), 7)
    decided = [forest.classes_[exported.decide(X[i : i + 1])[0]] for i in rows]
    assert decided == list(forest.predict(X[list(rows)]))


def test_a_model_with_camera_features_is_refused_with_what_to_do(data):
    model = fit(data, "imu+camera_com", "rf", FAST, validate=False)
    with pytest.raises(AnalysisError, match="reads the /board sensors only"):
        OnlineClassifier(model)


def test_a_session_with_the_classifier_records_its_decisions_as_offline_evaluation(
    forest_dir, tmp_path
):
    """`/grasp_state` in the trial files is what offline evaluation of those trials says."""
    from analysis import load

    rig = read_rig(None)
    sim = rig.config.sim.model_copy(update={"profile": "ideal"})
    rig = type(rig)(rig.config.model_copy(update={"sim": sim}), rig.source, rig.text)
    run = start_session(
        "pick-assist", 2, rig=rig, seed=21, out=tmp_path, classifier=load_online(forest_dir)
    )
    results = run.run()
    assert all(r.status == "complete" for r in results)
    path = Path(run.session.path)
    label_session(path)
    ds = tmp_path / "ds"
    build_dataset(ds, by_session={"train": [path]}, config=BuildConfig(workers=1))
    data = load_data(ds)
    model = load(forest_dir)  # its own normalisation, whatever this dataset's is
    offline = _offline_by_time(model, data, "train")
    files = _trial_files(data, ds)
    classes = list(model.classes)
    for trial_id, rows in offline.items():
        trial = open_trial(files[trial_id])
        states = {
            m.data["sample_time_ns"]: classes.index(m.data["state"])
            for m in trial.messages("/grasp_state")
        }
        boards = trial.topics["/board"]
        assert trial.topics["/grasp_state"] == boards  # one decision per /board sample
        _assert_same(rows, states)
        outcome = trial.metadata["outcome"]
        assert outcome["classifier_decisions"] == str(boards)
        assert outcome["classifier_faults"] == "0" and outcome["classifier_dropped"] == "0"
