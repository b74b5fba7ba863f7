"""Grasp-state classifiers on a small simulated dataset: sensors, windows, filter, models,
persistence, reports and the `rig analyze` commands."""

import json
import os
import re
import shutil

import numpy as np
import pytest

import datasets
from analysis import (
    PAPER_COMBINATIONS,
    SENSORS,
    AnalysisError,
    FeatureMismatchError,
    ForestConfig,
    LSTMConfig,
    UnknownSensorError,
    combos,
    evaluate,
    fit,
    load,
    load_data,
    majority,
    save,
    sensor_set,
)
from analysis.ablation_study import ablation
from analysis.events import EVENTS
from analysis.paper import CLASSES, PAPER_EVENTS
from analysis.report import TIMING, write_combos_report
from analysis.sensors import columns
from analysis.tables import ablation_beside_paper, combos_beside_paper
from analysis.windows import fft_features, window_view
from datasets.build import BuildConfig, build_dataset
from datasets.labelling import label_session
from rig.errors import OutputExistsError
from rig_suite.cli import main
from tests.conftest import record_session
from tests.datasets_sessions import session

FAST = ForestConfig(n_estimators=12, stride=3, seed=3)
MACRO_F1_FLOOR = 0.97  # measured 1.000 on this dataset; a broken model or split falls well below
BEST = "imu+tension+tactile+camera_com"


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory):
    base = tmp_path_factory.getbasetemp()
    out = tmp_path_factory.mktemp("analysis") / "ds"
    sessions = [session(base, "slip"), session(base, "pick")]
    build_dataset(out, sessions, config=BuildConfig(seed=1, fractions=(0.5, 0.25, 0.25)))
    return out


@pytest.fixture(scope="module")
def data(dataset_dir):
    return load_data(dataset_dir)


@pytest.fixture(scope="module")
def forest(data):
    return fit(data, BEST, "rf", FAST, jobs=1)


def test_sensor_sets_are_canonical_and_unknown_names_are_listed():
    assert sensor_set("tension+imu") == sensor_set(["imu", "tension"])
    assert sensor_set("tension+imu").key == "imu+tension"
    assert sensor_set("imu+camera_com").label == "IMU/Camera"
    with pytest.raises(UnknownSensorError) as e:
        sensor_set("imu+force")
    assert "force" in str(e.value) and all(s in str(e.value) for s in SENSORS)
    assert len(set(PAPER_COMBINATIONS)) == 12
    assert PAPER_COMBINATIONS[0].key == "imu+ir"
    assert PAPER_COMBINATIONS[-1].key == BEST


def test_sensors_map_to_the_manifest_columns(data):
    periodic, other = columns(data.features, sensor_set("imu+tension+camera_com"))
    assert len(periodic) == 18 and all(re.match(r"(accel|gyro)_\d_\d$", c) for c in periodic)
    assert other == ["tension", "camera_com_x", "camera_com_y"]
    for name, count in [("camera_regions", 7), ("camera_pca", 5), ("camera_pixels", 1)]:
        assert len(columns(data.features, sensor_set(name))[1]) == count
    assert "loadcell_force_n" not in data.feature_names


def test_windows_are_causal_per_trial_and_edge_padded():
    rng = np.random.default_rng(0)
    X = rng.random((40, 2)).astype(np.float32)
    groups = np.repeat([0, 1], 20)
    base = fft_features(X, X[:, :1], groups, length=5)
    changed = X.copy()
    changed[10:] += 1.0  # the future of rows < 10, and all of trial 1
    after = fft_features(changed, changed[:, :1], groups, length=5)
    assert np.array_equal(base[:10], after[:10])
    view, first = window_view(X, groups, 5)
    assert np.array_equal(view[first[20]], np.repeat(X[20:21].T, 5, axis=1))  # padded
    assert np.array_equal(view[first[24]], X[20:25].T)
    # a constant window has only the DC bin, which is its mean
    assert np.allclose(base[20, 1:3], 0) and np.isclose(base[20, 0], X[20, 0])
    # the sensor without an FFT comes as its window's samples, oldest first, edge-padded
    assert np.array_equal(base[24, 6:], X[20:25, 0])
    assert np.array_equal(base[21, 6:], X[[20, 20, 20, 20, 21], 0])
    last = fft_features(X, X[:, :1], groups, length=5, others="last")
    assert np.array_equal(last[:, :6], base[:, :6]) and np.array_equal(last[:, 6], X[:, 0])


def test_majority_filter_is_causal_and_starts_again_each_trial():
    pred = np.array([0, 1, 1, 0, 1, 1, 1, 3, 3, 3])
    groups = np.array([0] * 7 + [1] * 3)
    out = majority(pred, groups, 4, window=3)
    # sample 1: votes (pad 0, 0, 1): 0; sample 2: (0, 1, 1): 1; sample 3: (1, 1, 0): 1
    assert out.tolist() == [0, 0, 1, 1, 1, 1, 1, 3, 3, 3]
    # a tie keeps the sample's own class: votes (0, 1) with window 2
    assert majority(np.array([0, 1]), np.array([0, 0]), 4, window=2).tolist() == [0, 1]
    changed = pred.copy()
    changed[5:] = 2
    assert np.array_equal(majority(changed, groups, 4, 3)[:5], out[:5])


def test_forest_scores_the_simulated_test_split(data, forest):
    ev = evaluate(forest, data, "test")
    assert ev.metrics["samples"] == len(data.split("test"))
    # the simulated classes are well apart: the forest gets almost every sample right
    assert ev.metrics["macro_f1"] >= MACRO_F1_FLOOR, ev.metrics["macro_f1"]
    assert ev.metrics["accuracy"] >= 0.98
    cm = np.array(ev.metrics["confusion"])
    assert cm.sum() == len(ev.y_true) and np.trace(cm) == (ev.y_true == ev.y_pred).sum()
    assert forest.meta["training"]["val"]["split"] == "val"


def test_saved_forest_predicts_the_same_and_records_what_it_needs(tmp_path, data, forest):
    folder = save(forest, tmp_path / "m")
    meta = json.loads((folder / "model.json").read_text())
    assert meta["sensors"] == BEST and meta["kind"] == "rf"
    assert meta["dataset"]["manifest_sha256"] == data.info["manifest_sha256"]
    # the IMU's 18 columns through a 13-bin FFT, the other four over the 25-sample window
    assert len(meta["model_features"]) == 18 * 13 + 4 * 25
    assert meta["model_features"][-1] == "camera_com_y_lag0"
    assert meta["config"]["others"] == "window"
    assert set(meta["normalisation"]["min"]) == set(forest.inputs)
    assert meta["versions"]["scikit-learn"] and meta["versions"]["skops"]
    loaded = load(folder)
    X, g = data.take("test", loaded.inputs), data.split("test").groups
    assert np.array_equal(loaded.predict(X, g), forest.predict(X, g))
    with pytest.raises(OutputExistsError, match="already holds a model"):
        save(forest, folder)


def test_a_forest_saved_before_windowed_inputs_still_loads_and_predicts_the_same(tmp_path, data):
    """A model.json without `others` (saved before 2026-12-24) read its last samples."""
    old = fit(data, BEST, "rf", ForestConfig(n_estimators=12, stride=3, seed=3, others="last"))
    folder = save(old, tmp_path / "m")
    meta = json.loads((folder / "model.json").read_text())
    assert len(meta["model_features"]) == 18 * 13 + 4
    del meta["config"]["others"]
    (folder / "model.json").write_text(json.dumps(meta))
    loaded = load(folder)
    assert loaded.config.others == "last"
    X, g = data.take("test", loaded.inputs), data.split("test").groups
    assert np.array_equal(loaded.predict(X, g), old.predict(X, g))


def test_forest_refuses_an_unknown_way_to_read_the_other_sensors():
    with pytest.raises(AnalysisError, match="others is window .* or last .*, not 'lag'"):
        ForestConfig(others="lag")  # type: ignore[arg-type]


def test_loading_refuses_untrusted_types_and_tampered_files(tmp_path, forest):
    import skops.io as sio
    from sklearn.preprocessing import FunctionTransformer

    folder = save(forest, tmp_path / "m")
    sio.dump(FunctionTransformer(os.system), folder / "model.skops")
    with pytest.raises(AnalysisError, match="does not match its sha256"):
        load(folder)
    meta = json.loads((folder / "model.json").read_text())
    meta["estimator"]["sha256"] = (
        __import__("hashlib").sha256((folder / "model.skops").read_bytes()).hexdigest()
    )
    (folder / "model.json").write_text(json.dumps(meta))
    with pytest.raises(AnalysisError, match="holds types a forest does not"):
        load(folder)


def test_a_model_refuses_a_dataset_with_other_features(tmp_path, dataset_dir, forest, capsys):
    from analysis import check_features

    folder = save(forest, tmp_path / "m")
    copy = tmp_path / "other"
    shutil.copytree(dataset_dir, copy)
    manifest = json.loads((copy / "manifest.json").read_text())
    for f in manifest["features"]:
        if f["name"] == "tension":
            f["unit"] = "N"
    manifest["features"] = [f for f in manifest["features"] if f["name"] != "camera_com_y"]
    (copy / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(FeatureMismatchError) as e:
        check_features(load(folder), load_data(copy))
    assert "camera_com_y" in str(e.value) and "tension unit 'counts' here 'N'" in str(e.value)
    assert main(["analyze", "evaluate", str(folder), "--dataset", str(copy)]) == 2
    out = capsys.readouterr().out
    assert "does not match dataset" in out and "Traceback" not in out


def test_train_and_evaluate_commands_write_reports(tmp_path, dataset_dir, capsys):
    model = tmp_path / "model"
    args = ["analyze", "train", "--dataset", str(dataset_dir), "--sensors", "tension+imu"]
    args += ["--out", str(model), "--trees", "8", "--stride", "4", "--jobs", "1"]
    assert main(args) == 0
    assert {"model.skops", "model.json", "report.md", "confusion-val.png"} <= {
        p.name for p in model.iterdir()
    }
    assert list(model.glob("timeline-val-*.png"))
    assert main(["analyze", "evaluate", str(model), "--dataset", str(dataset_dir)]) == 0
    out = capsys.readouterr().out
    assert "test: F1 no_slip" in out
    report_dir = model / f"evaluate-{dataset_dir.name}-test"
    report = (report_dir / "report.md").read_text()
    for row in ("**No Slip**", "**Missed Slips**", "**Unsustained Successful Pick**"):
        assert row in report
    pngs = sorted(report_dir.glob("*.png"))
    assert any(p.name.startswith("timeline-test-") for p in pngs)
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)


@pytest.mark.parametrize(
    "args, message",
    [
        (["train", "--sensors", "imu+sonar", "--out", "{tmp}/m"], "known sensors: imu, ir"),
        (["ablation", "--split", "plant", "--model", "rf", "--out", "{tmp}/a"], "no 'plant' split"),
        (["train", "--sensors", "imu", "--others", "lag", "--out", "{tmp}/m"], "others is window"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, dataset_dir, capsys, args, message):
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    assert main(["analyze", *args, "--dataset", str(dataset_dir)]) == 2
    out = capsys.readouterr().out
    assert message in out and len(out.strip().splitlines()) == 1


def test_train_command_reads_the_other_sensors_as_asked(tmp_path, dataset_dir):
    """`--others last` gives the old forest: one column per sensor without an FFT."""
    model = tmp_path / "model"
    args = ["analyze", "train", "--dataset", str(dataset_dir), "--sensors", "imu+ir"]
    args += ["--out", str(model), "--trees", "4", "--stride", "6", "--jobs", "1"]
    assert main([*args, "--others", "last"]) == 0
    meta = json.loads((model / "model.json").read_text())
    assert meta["config"]["others"] == "last"
    assert meta["model_features"][18 * 13 :] == ["ir"]


def test_same_seed_same_model_and_same_report(tmp_path, data):
    a = fit(data, "imu+tactile", "rf", FAST, jobs=2, validate=False)
    b = fit(data, "imu+tactile", "rf", FAST, jobs=1, validate=False)
    X, g = data.take("val", a.inputs), data.split("val").groups
    assert np.array_equal(a.predict(X, g), b.predict(X, g))
    reports = []
    for run, jobs in (("one", 1), ("two", 2)):
        sets = tuple(sensor_set(s) for s in ("imu+ir", "imu+tension"))
        result = combos(data, {"rf": FAST}, sets, jobs=jobs)
        text = write_combos_report(result, data, tmp_path / run, n_trials=2).read_text()
        reports.append(text.split(TIMING)[0])
        assert "| **Missed Slips** |" in text and "**Baseline IMU/IR**" in text
    assert reports[0] == reports[1]


def test_ablation_command_writes_the_papers_table(tmp_path, dataset_dir):
    out = tmp_path / "ablation"
    args = ["analyze", "ablation", "--dataset", str(dataset_dir), "--model", "rf"]
    assert main([*args, "--trees", "4", "--jobs", "1", "--out", str(out)]) == 0
    report = (out / "report.md").read_text()
    assert "| **IMU** | **IR** | **Tension** | **Tactile** |" in report
    assert "| **COM** | **Regions** | **Pixel** | **PCA** |" in report
    assert report.count("| **Successful Pick** |") == 4  # its table, then beside the paper's
    assert "## Beside the paper" in report
    assert re.search(r"Random Forest: \d+ of 32 cells within ±10 points of the paper's", report)
    assert {"ablation-rf.png", "confusion-rf.png"} <= {p.name for p in out.glob("*.png")}
    assert list(out.glob("timeline-rf-*.png"))


def test_each_ablation_cell_is_set_beside_the_paper_s_and_counted_within_ten_points():
    def scores(*f1: float) -> dict:
        return {"per_class": {c: {"f1": f} for c, f in zip(CLASSES, f1, strict=True)}}

    result = {
        "classes": list(CLASSES),
        "models": ["rf", "lstm"],
        "sensors": ["imu", "tactile", "imu+ir"],
        "results": {
            "imu": {"rf": scores(0.9, 0.9, 0.9, 0.9), "lstm": scores(0.7, 0.7, 0.7, 0.7)},
            "tactile": {"rf": scores(0.94, 0.94, 0.996, 0.94), "lstm": scores(0.9, 0.9, 0.9, 0.9)},
            "imu+ir": {"rf": scores(1, 1, 1, 1), "lstm": scores(1, 1, 1, 1)},  # not the paper's
        },
    }
    text, tally = ablation_beside_paper(result)
    rf, lstm = text.split("| **LSTM** |")
    # the paper's forest: IMU 96 66 97 69, tactile 96 85 89 86; its LSTM: IMU 97 73 99 75,
    # tactile 94 85 87 83
    assert "| **No Slip** | **90 (96)** | **94 (96)** |" in rf
    assert "| **Slip** | 90 (66) | **94 (85)** |" in rf
    # 99.6 is 10.6 points from 89: out, though it reads 100
    assert "| **Failed Grasp** | **90 (97)** | 100 (89) |" in rf
    assert "| **Successful Pick** | 90 (69) | **94 (86)** |" in rf
    assert "| **Slip** | **70 (73)** | **90 (85)** |" in lstm
    assert "IMU/IR" not in text
    assert tally == {"rf": (5, 8), "lstm": (6, 8)}
    assert "Random Forest: 5 of 8 cells within ±10 points of the paper's." in rf
    assert "LSTM: 6 of 8 cells within ±10 points of the paper's." in lstm


def test_the_paper_s_combinations_set_their_events_beside_its_counts_on_test_and_plant():
    counts = dict.fromkeys(EVENTS, 0)

    def scored(**counts_by_split) -> dict:
        return {s: {"events": {"counts": {**counts, **c}}} for s, c in counts_by_split.items()}

    outcomes = {"trials": 6, "outcomes": {"failed_grasp": 3, "successful_pick": 3}}
    result = {
        "combinations": ["imu+ir", "ir+tactile"],
        "labels": {"imu+ir": "IMU/IR", "ir+tactile": "IR/Tactile"},
        "splits": ["val", "test", "plant"],
        "dataset": {"splits": {"test": outcomes, "plant": outcomes}},
        "results": {
            "imu+ir": {
                "rf": {
                    "splits": scored(
                        test={"missed_slip": 2}, plant={"unsustained_successful_pick": 9}
                    )
                },
                "lstm": {"splits": scored(test={"missed_slip": 5}, plant={})},
            },
            "ir+tactile": {"rf": {"splits": scored(test={}, plant={})}},  # not the paper's
        },
    }
    text = combos_beside_paper(result)
    # the paper's IMU/IR: 4 (4) missed slips on test, 14 (14) unsustained picks on plant
    assert "| IMU/IR | Missed Slips | 2 (5) | 4 (4) | 0 (0) | 3 (4) |" in text
    assert "| IMU/IR | Unsustained Successful Pick | 0 (0) | 1 (1) | 9 (0) | 14 (14) |" in text
    assert "IR/Tactile" not in text
    assert text.count("| IMU/IR |") == len(EVENTS)
    assert "test: this 3 Failed Grasp/3 Successful Pick, the paper's 50 trials" in text
    # every combination the analysis runs as the paper's has the paper's counts
    assert set(PAPER_EVENTS) == {c.key for c in PAPER_COMBINATIONS}
    no_plant = combos_beside_paper(result | {"splits": ["val", "test"]})
    assert "| IMU/IR | Missed Slips | 2 (5) | 4 (4) |\n" in no_plant
    assert "plant: this" not in no_plant


def test_ablation_by_folds_scores_every_sensor(data):
    sets = (sensor_set("tension"), sensor_set("camera_com"))
    result = ablation(data, {"rf": FAST}, sets, folds=2, seed=0, jobs=1)
    assert result["sensors"] == ["tension", "camera_com"]
    f1 = result["results"]["tension"]["rf"]["per_class"]["failed_grasp"]
    # the table's figure is the mean of each fold fitted and scored on its own
    from analysis.parallel import fold_data

    folds = []
    for fold in range(2):
        part = fold_data(data, ("train", "val"), 2, fold, 0)
        scored = evaluate(fit(part, "tension", "rf", FAST, jobs=1), part, "val")
        folds.append(scored.metrics["per_class"]["failed_grasp"]["f1"])
    assert f1["f1"] == pytest.approx(np.mean(folds), abs=1e-12)
    assert f1["f1_std"] == pytest.approx(np.std(folds, ddof=1), abs=1e-12)


def test_a_missing_split_is_named(data):
    with pytest.raises(AnalysisError, match="no 'plant' split"):
        data.split("plant")
    with pytest.raises(datasets.DatasetError):
        load_data(data.info["path"] + "-missing")


def test_lstm_trains_saves_and_repeats(tmp_path, data):
    # no skip: scripts/test.sh installs the lstm extra, so a missing torch is a failure
    config = LSTMConfig(hidden=8, epochs=2, subsample=6, batch=128, seed=4, device="cpu")
    a = fit(data, "imu+tension", "lstm", config, jobs=1)
    b = fit(data, "imu+tension", "lstm", config, jobs=1, validate=False)
    assert all(np.array_equal(a.estimator[k].numpy(), b.estimator[k].numpy()) for k in a.estimator)
    assert len(a.meta["training"]["history"]) == 2
    assert "val_loss" in a.meta["training"]["history"][0]
    loaded = load(save(a, tmp_path / "lstm"))
    X, g = data.take("test", loaded.inputs), data.split("test").groups
    assert np.array_equal(loaded.predict(X, g), a.predict(X, g))
    assert loaded.config.filter == 15 and (tmp_path / "lstm" / "model.pt").exists()


@pytest.fixture(scope="module")
def extra_sessions(tmp_path_factory):
    """Two more labelled sessions, for test and plant: trials no training split holds."""
    extra = {}
    for split, seed in (("test", 12), ("plant", 13)):
        path = record_session(tmp_path_factory.mktemp(split), "pick", 2, seed).session.path
        label_session(path)
        extra[split] = [path]
    return extra


@pytest.fixture(scope="module")
def plant_only_dir(tmp_path_factory, extra_sessions):
    """A dataset of the plant session's trials alone, for `combos --plant`."""
    out = tmp_path_factory.mktemp("plant-only") / "plants"
    build_dataset(out, by_session={"train": extra_sessions["plant"]}, config=BuildConfig(workers=1))
    return out


@pytest.fixture(scope="module")
def plant_dataset_dir(tmp_path_factory, extra_sessions):
    """Built by session: the shared sessions to train on, two more for test and plant."""
    base = tmp_path_factory.getbasetemp()
    extra = extra_sessions
    out = tmp_path_factory.mktemp("plant") / "ds-plant"
    by_session = {"train": [session(base, "slip"), session(base, "pick")], **extra}
    build_dataset(out, by_session=by_session, config=BuildConfig(workers=1))
    return out


def test_combos_use_the_datasets_own_plant_split(tmp_path, plant_dataset_dir, dataset_dir, capsys):
    data = load_data(plant_dataset_dir)
    assert set(data.splits) == {"train", "test", "plant"}  # val is empty: absent
    out = tmp_path / "combos"
    args = ["analyze", "combos", "--dataset", str(plant_dataset_dir), "--sensors", "imu+ir"]
    args += ["--model", "rf", "--trees", "4", "--jobs", "1", "--trials", "1", "--out", str(out)]
    assert main(args) == 0
    report = (out / "report.md").read_text()
    o = json.loads((plant_dataset_dir / "manifest.json").read_text())["splits"]["plant"]
    o = o["outcomes"]
    plant = f"{o.get('failed_grasp', 0)} Failed Grasp/{o.get('successful_pick', 0)} Successful"
    assert f"Real Plant Data: {plant} Pick" in report
    assert "n/a" not in report.split("## Per-class F1")[0]
    args += ["--plant", str(dataset_dir), "--overwrite"]
    assert main(args) == 2
    assert "has a plant split of its own" in capsys.readouterr().out


def test_a_plant_dataset_that_shares_trials_with_the_training_data_is_refused(
    tmp_path, dataset_dir, capsys
):
    args = ["analyze", "combos", "--dataset", str(dataset_dir), "--plant", str(dataset_dir)]
    assert main([*args, "--model", "rf", "--sensors", "imu", "--out", str(tmp_path / "c")]) == 2
    out = capsys.readouterr().out
    assert "shares 8 trial(s) with ds" in out and "trials the models never saw" in out


def test_combos_command_with_a_plant_dataset(tmp_path, dataset_dir, plant_only_dir, capsys):
    out = tmp_path / "combos"
    args = ["analyze", "combos", "--dataset", str(dataset_dir), "--plant", str(plant_only_dir)]
    args += ["--sensors", "imu+tension", "--model", "rf", "--trees", "6", "--stride", "5"]
    args += ["--jobs", "1", "--trials", "1", "--out", str(out)]
    assert main(args) == 0
    report = (out / "report.md").read_text()
    assert "Real Plant Data: " in report and "none in this dataset" not in report
    assert "| **Testing Data** | **Plant Data** |" in report
    assert "n/a" not in report.split("## Per-class F1")[0]
    assert (out / "results.json").exists() and list(out.glob("timeline-plant-*.png"))


def test_lstm_without_torch_names_the_extra(tmp_path, dataset_dir, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "torch", None)  # as if not installed
    args = ["analyze", "train", "--dataset", str(dataset_dir), "--sensors", "imu"]
    assert main([*args, "--model", "lstm", "--out", str(tmp_path / "m")]) == 2
    out = capsys.readouterr().out
    assert "pip install -e '.[lstm]'" in out and len(out.strip().splitlines()) == 1


def test_the_same_recorded_trials_fit_the_same_forest_whatever_their_sessions_ids(data):
    """Recorded again from the same seeds, a session has the same bytes and a new random
    uid, which starts its trials' ids: the dataset's rows come in another order. The
    forest is fitted on its trials in an order of their own content, so it is the same
    forest, tree for tree, and decides every validation row the same."""
    import dataclasses

    from analysis.data import Split

    train = data.split("train")
    # new ids that sort the other way round, and the rows in their order, as a dataset
    # of the sessions recorded again would hold them
    renamed = {t: f"{len(train.trial_ids) - k:04d}-{t}" for k, t in enumerate(train.trial_ids)}
    by_new_id = sorted(range(len(train.trial_ids)), key=lambda g: renamed[train.trial_ids[g]])
    order = np.concatenate([np.flatnonzero(train.groups == g) for g in by_new_id])
    regrouped = np.repeat(np.arange(len(by_new_id)), [np.sum(train.groups == g) for g in by_new_id])
    again = dataclasses.replace(
        data,
        splits={
            **data.splits,
            "train": Split(
                train.X[order],
                train.y[order],
                regrouped,
                [renamed[train.trial_ids[g]] for g in by_new_id],
                train.t_s[order],
            ),
        },
    )
    assert not np.array_equal(again.split("train").y, train.y)  # the rows did move
    first, second = (fit(d, "imu+ir", "rf", FAST, validate=False) for d in (data, again))
    for a, b in zip(first.estimator.estimators_, second.estimator.estimators_, strict=True):
        assert np.array_equal(a.tree_.threshold, b.tree_.threshold)
    val = data.split("val")
    rows = data.take("val", first.inputs)
    assert np.array_equal(first.predict(rows, val.groups), second.predict(rows, val.groups))


def test_trials_of_two_sessions_with_the_same_folder_name_are_named_apart():
    from analysis.data import trial_names

    # two rigs (or two study workers) started a session in the same second
    sources = [
        {
            "trial_id": "aaaa1111-0001",
            "session": "20261225T1233Z_mixed",
            "session_uid": "aaaa1111-x",
            "trial": 1,
        },
        {
            "trial_id": "bbbb2222-0001",
            "session": "20261225T1233Z_mixed",
            "session_uid": "bbbb2222-y",
            "trial": 1,
        },
        {
            "trial_id": "cccc3333-0002",
            "session": "20261225T1301Z_mixed",
            "session_uid": "cccc3333-z",
            "trial": 2,
        },
    ]
    names = trial_names(sources)
    assert names == {
        "aaaa1111-0001": "20261225T1233Z_mixed (aaaa1111)/trial-0001",
        "bbbb2222-0001": "20261225T1233Z_mixed (bbbb2222)/trial-0001",
        "cccc3333-0002": "20261225T1301Z_mixed/trial-0002",
    }
