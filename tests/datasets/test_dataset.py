"""`rig dataset build` and `datasets.load`: splits, columns, camera features, bad input."""

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

import datasets
from datasets.build import BuildConfig, build_dataset
from datasets.errors import BadInputError
from datasets.extract import board_columns
from datasets.labels import file_sha256, label_path, read_labels
from rig_suite.cli import main
from tests.datasets_sessions import copy_session, session


@pytest.fixture(scope="module")
def slip(tmp_path_factory):
    return session(tmp_path_factory.getbasetemp(), "slip")


@pytest.fixture(scope="module")
def pick(tmp_path_factory):
    return session(tmp_path_factory.getbasetemp(), "pick")


@pytest.fixture(scope="module")
def built(tmp_path_factory, slip, pick):
    out = tmp_path_factory.mktemp("ds") / "ds"
    build_dataset(out, [slip, pick], config=BuildConfig(seed=5, workers=1))
    return datasets.load(out)


def _files(path: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(path.iterdir())}


def test_the_same_inputs_give_the_same_dataset(tmp_path, built, slip, pick, capsys):
    # another order of sessions, two worker processes, through the CLI
    args = ["dataset", "build", str(pick), str(slip), "--out", str(tmp_path / "b"), "--seed", "5"]
    assert main(args) == 0
    assert _files(tmp_path / "b") == _files(built.path)
    assert "8 trials" in capsys.readouterr().out


def test_splits_hold_whole_trials_and_share_none(built):
    ids = {split: set(built[split]["trial_id"]) for split in ("train", "val", "test")}
    assert not ids["train"] & ids["val"] and not ids["train"] & ids["test"]
    assert not ids["val"] & ids["test"]
    assert sum(len(v) for v in ids.values()) == 8
    splits = built.manifest["splits"]
    for split, members in ids.items():
        assert set(splits[split]["trial_ids"]) == members
        assert splits[split]["trials"] == len(members)
        assert (built[split]["split"] == split).all()
        counts = built[split]["label"].value_counts().to_dict()
        assert {k: v for k, v in splits[split]["classes"].items() if v} == counts


def test_a_seeded_split_is_stratified_by_outcome(built):
    outcomes = {s["trial_id"]: s["outcome"] for s in built.manifest["sources"]}
    train = {outcomes[t] for t in built.manifest["splits"]["train"]["trial_ids"]}
    assert train == set(outcomes.values())  # every outcome is represented in training


def test_split_by_session_keeps_each_session_whole(tmp_path, slip, pick):
    out = tmp_path / "bysession"
    args = ["dataset", "build", "--train", str(slip), "--test", str(pick), "--out", str(out)]
    assert main([*args, "--workers", "1"]) == 0
    ds = datasets.load(out)
    assert set(ds["train"]["session"]) == {slip.name}
    assert set(ds["test"]["session"]) == {pick.name}
    assert len(ds["val"]) == 0
    assert ds.manifest["config"]["split"]["mode"] == "by_session"


def test_a_split_option_given_twice_takes_the_sessions_of_both(tmp_path, slip, pick, mixed):
    # argparse's default for a repeated option keeps only the last: the training split
    # would silently have lost the slip session
    out = tmp_path / "repeated"
    args = ["dataset", "build", "--train", str(slip), "--train", str(pick)]
    assert main([*args, "--test", str(mixed), "--out", str(out), "--workers", "1"]) == 0
    ds = datasets.load(out)
    assert set(ds["train"]["session"]) == {slip.name, pick.name}
    assert set(ds["test"]["session"]) == {mixed.name}


def test_feature_columns_are_what_the_manifest_says_in_its_units(built):
    features = built.manifest["features"]
    names = [f["name"] for f in features]
    assert built.feature_names == names
    units = {f["name"]: f["unit"] for f in features}
    assert units["accel_0_0"] == "m/s^2" and units["gyro_2_2"] == "rad/s"
    assert units["ir"] == units["tension"] == units["tactile"] == "counts"
    assert units["camera_pixels"] == "px" and units["camera_com_x"] == "px"
    assert [n for n in names if n.startswith("camera_region_")] == [
        f"camera_region_{i}" for i in range(7)
    ]
    assert [n for n in names if n.startswith("camera_pca_")] == [
        f"camera_pca_{i}" for i in range(5)
    ]
    frame = built["train"]
    assert list(frame.columns) == [c["name"] for c in built.manifest["columns"]]
    # the board's values arrive in SI: gravity on the IMUs
    g = np.linalg.norm(frame[["accel_2_0", "accel_2_1", "accel_2_2"]].to_numpy(), axis=1)
    assert 9.0 < np.median(g) < 10.6


def test_the_load_cell_is_kept_for_labels_but_is_never_a_feature(built):
    names = built.feature_names
    assert not [n for n in names if "load" in n or "force" in n]
    columns = {c["name"]: c for c in built.manifest["columns"]}
    assert columns["loadcell_force_n"]["feature"] is False
    assert columns["loadcell_force_n"]["unit"] == "N"
    assert "loadcell_force_n" in built["train"].columns
    arrays = built.arrays("train")
    assert arrays.X.shape == (len(built["train"]), len(names))
    assert "loadcell_force_n" not in arrays.feature_names


def test_a_load_cell_digitised_by_the_board_is_not_a_feature_either():
    declared = [
        {"name": "ir", "dtype": "uint16", "shape": [], "unit": "counts"},
        {"name": "loadcell_counts", "dtype": "int32", "shape": [], "unit": "counts"},
        {"name": "accel", "dtype": "float32", "shape": [3, 3], "unit": "m/s^2"},
    ]
    columns = board_columns(declared, BuildConfig().not_features)
    assert [(c.name, c.feature) for c in columns[:2]] == [("ir", True), ("loadcell_counts", False)]
    assert columns[2].name == "accel_0_0" and columns[-1].name == "accel_2_2"
    assert columns[-1].index == (2, 2) and columns[-1].unit == "m/s^2"


def test_camera_features_follow_the_fruit_and_the_pixel_count_falls_to_zero(built):
    frame = built.frames
    rows = next(f for f in frame.values() if (f["label"] == "failed_grasp").any())
    failed = rows[rows["trial_id"].isin(rows.loc[rows["label"] == "failed_grasp", "trial_id"])]
    for _trial_id, trial in failed.groupby("trial_id"):
        labels = trial["label"].to_numpy()
        t = trial["t_s"].to_numpy()
        t_fail = t[np.argmax(labels == "failed_grasp")]
        before = trial[t < t_fail]
        after = trial[t >= t_fail + 0.05]  # the next frame is at most 1/30 s away
        # before the trial's first frame (at most 1/30 s of samples): the "no frame yet" row
        first = int(np.argmax(before["camera_pixels"].to_numpy() > 0))
        assert first <= 5
        assert (before[["camera_com_x", "camera_com_y"]].iloc[:first] == 0).all().all()
        assert (before["camera_pixels"].iloc[first : first + 10] > 10_000).all()
        assert (after["camera_pixels"] == 0).all()
        slipping = trial[trial["label"] == "slip"]
        if len(slipping) > 10:
            assert slipping["camera_pixels"].iloc[-1] < slipping["camera_pixels"].iloc[0]
            assert slipping["camera_com_y"].nunique() > 1


def test_normalisation_is_fit_on_training_rows_and_stored_not_applied(built):
    norm = built.normalisation
    train = built["train"]
    for name in ("ir", "accel_0_0", "camera_pca_0"):
        assert norm["min"][name] == pytest.approx(float(train[name].min()))
        assert norm["max"][name] == pytest.approx(float(train[name].max()))
    assert train["ir"].max() > 1  # raw counts in the table
    scaled = built.scaler().transform(built.arrays("train").X)
    assert scaled.min() >= -1e-6 and scaled.max() <= 1 + 1e-6


def test_the_manifest_records_sources_labels_config_and_pca(built, slip):
    m = built.manifest
    src = m["sources"][0]
    assert len(src["sha256"]) == 64 and Path(src["file"]).exists()
    assert src["labels"]["revision"] >= 1 and src["labels"]["source"] == "auto"
    assert len(src["labels"]["sha256"]) == 64
    split = {"mode": "by_trial", "seed": 5, "fractions": [0.7, 0.15, 0.15], "stratify": "outcome"}
    assert m["config"]["split"] == split
    assert m["config"]["camera"]["regions"] == 7
    assert len(m["pca"]["components"]) == 5
    assert len(m["pca"]["components"][0]) == len(m["pca"]["mean"]) == 32 * 18 * 3
    assert m["excluded"] == []


def test_load_returns_frames_and_arrays_with_feature_names(built):
    a = built.arrays("val", features=["ir", "tension"])
    assert a.X.dtype == np.float32 and a.X.shape[1] == 2 and a.feature_names == ["ir", "tension"]
    assert a.classes == ["no_slip", "slip", "failed_grasp", "successful_pick"]
    assert set(np.unique(a.y)) <= {0, 1, 2, 3}
    assert len(a.groups) == len(a.y) == len(a.t_s)


def _rewrite(path: Path, topic: str = "", outcome: dict | None = None) -> None:
    """Rewrite a trial file without the messages of `topic`, or with `outcome` merged in.

    The journal's sha256 is changed to match, as if the trial had been recorded so:
    otherwise the file is corrupt, which is another test.
    """
    _write_without(path, topic, outcome)
    journal = path.parent / "journal.jsonl"
    sha = file_sha256(path)
    entries = [json.loads(line) for line in journal.read_text().splitlines()]
    for e in entries:
        if e.get("file") == path.name and e.get("sha256"):
            e["sha256"] = sha
    journal.write_text("".join(json.dumps(e) + "\n" for e in entries))


def _write_without(path: Path, topic: str, outcome: dict | None) -> None:
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        metadata = list(reader.iter_metadata())
        messages = list(reader.iter_messages())
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start()
        schema_ids = {
            sid: writer.register_schema(s.name, s.encoding, s.data)
            for sid, s in summary.schemas.items()
        }
        channel_ids = {
            cid: writer.register_channel(
                c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0), c.metadata
            )
            for cid, c in summary.channels.items()
            if c.topic != topic
        }
        for _schema, channel, message in messages:
            if channel.topic != topic:
                writer.add_message(
                    channel_ids[channel.id], message.log_time, message.data, message.publish_time
                )
        for m in metadata:
            extra = outcome if outcome and m.name == "outcome" else {}
            writer.add_metadata(m.name, {**m.metadata, **extra})
        writer.finish()


@pytest.fixture
def damaged(tmp_path, slip, pick):
    """Copies of both sessions with one bad trial of each kind."""
    s, p = copy_session(slip, tmp_path), copy_session(pick, tmp_path)
    label_path(s, 1).unlink()  # no labels
    data = (s / "trial-0002.mcap").read_bytes()
    (s / "trial-0002.mcap").write_bytes(data[: len(data) // 2])  # corrupt
    (s / "trial-0005.mcap.partial").write_bytes(data[:1000])  # crashed
    _rewrite(p / "trial-0001.mcap", topic="/camera/image")  # a missing topic
    review = ["label", "review", str(p), "--trial", "2", "--reviewer", "Ada"]
    assert main([*review, "--reject", "string snagged"]) == 0
    return s, p


def test_bad_trials_are_named_one_line_each_and_refused(tmp_path, damaged, capsys):
    s, p = damaged
    capsys.readouterr()
    out_dir = tmp_path / "refused"
    assert main(["dataset", "build", str(s), str(p), "--out", str(out_dir)]) == 2
    out = capsys.readouterr().out
    assert f"{s.name}/trial-0001: has no labels" in out
    assert f"{s.name}/trial-0005: crashed mid-trial" in out
    assert f"{p.name}/trial-0002: rejected by Ada in review: string snagged" in out
    assert "--skip-bad" in out
    assert not (out_dir / "manifest.json").exists()


def test_skip_bad_leaves_them_out_and_the_manifest_says_why(tmp_path, damaged):
    s, p = damaged
    out = tmp_path / "skipped"
    lines = []
    config = BuildConfig(workers=1)
    manifest = build_dataset(out, [s, p], config=config, skip_bad=True, log=lines.append)
    reasons = {e["trial_name"]: e["reason"] for e in manifest["excluded"]}
    bad = [f"{s.name}/trial-000{n}" for n in (1, 2, 5)] + [f"{p.name}/trial-000{n}" for n in (1, 2)]
    assert set(reasons) == set(bad)
    assert "no labels" in reasons[f"{s.name}/trial-0001"]
    assert "trial-0002.mcap is corrupt: its sha256 differs" in reasons[f"{s.name}/trial-0002"]
    assert "crashed" in reasons[f"{s.name}/trial-0005"]
    assert "missing topic /camera/image" in reasons[f"{p.name}/trial-0001"]
    assert "rejected by Ada" in reasons[f"{p.name}/trial-0002"]
    for name in reasons:
        assert any(name in line for line in lines)  # each named, never silently dropped
    assert len(manifest["sources"]) == 4  # of 4 + 4 recorded trials and one crashed
    ds = datasets.load(out)
    used = set().union(*(set(f["trial_id"]) for f in ds.frames.values()))
    assert used == {src["trial_id"] for src in manifest["sources"]}


def test_labels_for_another_version_of_the_file_are_refused(tmp_path, slip):
    s = copy_session(slip, tmp_path)
    d = json.loads(label_path(s, 3).read_text())
    d["file_sha256"] = "0" * 64
    label_path(s, 3).write_text(json.dumps(d))
    with pytest.raises(BadInputError) as e:
        build_dataset(tmp_path / "out", [s], config=BuildConfig(workers=1))
    assert "labels were made for another version of the file" in str(e.value)
    assert read_labels(s, 3).file_sha256 == "0" * 64  # nothing rewritten behind the user


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["dataset", "build", "--out", "OUT"], "give at least one session"),
        (["dataset", "build", "SLIP", "--train", "SLIP", "--out", "OUT"], "not both"),
        (["dataset", "build", "--test", "SLIP", "--out", "OUT"], "needs a training split"),
        (["dataset", "build", "SLIP", "--out", "OUT", "--fractions", "1", "1", "1"], "sum to 1"),
    ],
)
def test_bad_dataset_commands_say_what_is_wrong_in_one_line(tmp_path, slip, capsys, args, message):
    args = [str(slip) if a == "SLIP" else str(tmp_path / "o") if a == "OUT" else a for a in args]
    assert main(args) == 2
    out = capsys.readouterr().out.strip()
    assert message in out and len(out.splitlines()) == 1


def test_a_trial_that_failed_qa_when_recorded_is_named(tmp_path, slip):
    s = copy_session(slip, tmp_path)
    _rewrite(s / "trial-0004.mcap", outcome={"qa": "fail", "qa_reason": "/board at 120 Hz"})
    manifest = build_dataset(
        tmp_path / "out", [s], config=BuildConfig(workers=1, seed=1), skip_bad=True
    )
    [excluded] = manifest["excluded"]
    assert excluded["trial"] == 4
    assert "failed QA when recorded (/board at 120 Hz)" in excluded["reason"]


def test_the_newest_attempt_at_a_trial_is_used_and_must_be_labelled(tmp_path, slip, capsys):
    s = copy_session(slip, tmp_path)
    (s / "trial-0003.r2.mcap").write_bytes((s / "trial-0004.mcap").read_bytes())
    with pytest.raises(BadInputError) as e:
        build_dataset(tmp_path / "a", [s], config=BuildConfig(workers=1))
    assert "its labels are for trial-0003.mcap, not the newest attempt trial-0003.r2.mcap" in str(
        e.value
    )
    assert main(["label", str(s), "--trial", "3"]) == 0
    assert read_labels(s, 3).file == "trial-0003.r2.mcap"
    manifest = build_dataset(tmp_path / "b", [s], config=BuildConfig(workers=1))
    [src] = [src for src in manifest["sources"] if src["trial"] == 3]
    assert Path(src["file"]).name == "trial-0003.r2.mcap"
    assert src["superseded"] == ["trial-0003.mcap"]


def test_camera_features_are_configurable_from_a_file(tmp_path, slip):
    config = tmp_path / "build.toml"
    config.write_text(
        "[camera]\nreduce = 4\nregions = 5\npca_components = 3\nmin_saturation = 90\n"
        "[split]\nseed = 2\n"
    )
    out = tmp_path / "cam"
    args = ["dataset", "build", str(slip), "--out", str(out), "--config", str(config)]
    assert main([*args, "--workers", "1"]) == 0
    ds = datasets.load(out)
    camera = [n for n in ds.feature_names if n.startswith("camera_")]
    assert camera == ["camera_com_x", "camera_com_y", "camera_pixels"] + [
        f"camera_region_{i}" for i in range(5)
    ] + [f"camera_pca_{i}" for i in range(3)]
    assert ds.manifest["config"]["camera"]["reduce"] == 4
    assert ds.manifest["config"]["split"]["seed"] == 2
    config.write_text("[camera]\nno_such_setting = 1\n")
    assert main([*args, "--overwrite"]) == 2


def test_a_plant_set_comes_whole_by_session_and_loads_with_the_rest(tmp_path, slip, pick):
    out = tmp_path / "plant"
    args = ["dataset", "build", "--train", str(slip), "--plant", str(pick), "--out", str(out)]
    assert main([*args, "--workers", "1"]) == 0
    ds = datasets.load(out)
    assert list(ds.frames) == ["train", "val", "test", "plant"]
    assert set(ds["plant"]["session"]) == {pick.name}
    assert ds.manifest["splits"]["plant"]["trials"] == 4
    assert list(datasets.load(out, splits=["train"]).frames) == ["train"]


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    return session(tmp_path_factory.getbasetemp(), "mixed")


def test_per_outcome_keeps_the_first_n_of_each_end_and_lists_the_rest(tmp_path, slip, pick, mixed):
    # the paper's plant set is 15 failed grasps and 15 picks, picked from what was recorded
    outcomes = {s: [read_labels(s, t).outcome for t in range(1, 5)] for s in (pick, mixed)}
    assert outcomes[pick] == ["successful_pick"] * 4
    assert sorted(outcomes[mixed]) == ["failed_grasp"] * 2 + ["successful_pick"] * 2
    out = tmp_path / "balanced"
    args = ["dataset", "build", "--train", str(slip), "--plant", str(pick), str(mixed)]
    assert main([*args, "--per-outcome", "plant=2", "--out", str(out), "--workers", "1"]) == 0
    m = datasets.load(out).manifest
    kept = {(s["session"], s["trial"]) for s in m["sources"] if s["split"] == "plant"}
    failures = [t for t in range(1, 5) if outcomes[mixed][t - 1] == "failed_grasp"]
    # picks from the session given first, failures from the only one that has them
    assert kept == {(pick.name, 1), (pick.name, 2)} | {(mixed.name, t) for t in failures}
    assert m["splits"]["plant"]["outcomes"] == {"failed_grasp": 2, "successful_pick": 2}
    left = {(e["session"], e["trial"]): e["reason"] for e in m["unselected"]}
    assert len(left) == 4 and "past the first 2: per_outcome plant=2" in left[(pick.name, 3)]
    assert m["config"]["split"]["per_outcome"] == {"plant": 2}
    assert m["splits"]["train"]["trials"] == 4  # a split without a quota keeps every trial
    assert not m["excluded"]


def test_per_outcome_refuses_a_short_split_before_reading_a_trial(tmp_path, slip, mixed, capsys):
    args = ["dataset", "build", "--train", str(slip), "--plant", str(mixed), "--out"]
    assert main([*args, str(tmp_path / "o"), "--per-outcome", "plant=3"]) == 2
    out = capsys.readouterr().out
    assert "end in 2 failed_grasp, 2 successful_pick; per_outcome plant=3 needs 3 of each" in out
    assert "record another session" in out and "read " not in out
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--per-outcome", "plant"], "give SPLIT=N with N a whole number"),
        (["--per-outcome", "plant=0"], "give SPLIT=N with N a whole number"),
        (["--per-outcome", "val=5"], "names the val split, which is given no session"),
        (["--per-outcome", "holdout=5"], "names the holdout split"),
    ],
)
def test_a_bad_per_outcome_says_what_to_give(tmp_path, slip, pick, capsys, extra, message):
    args = ["dataset", "build", "--train", str(slip), "--plant", str(pick)]
    assert main([*args, "--out", str(tmp_path / "o"), *extra]) == 2
    out = capsys.readouterr().out.strip()
    assert message in out and len(out.splitlines()) == 1


def test_per_outcome_does_not_go_with_a_split_by_trial(tmp_path, slip, capsys):
    assert (
        main(
            ["dataset", "build", str(slip), "--out", str(tmp_path / "o"), "--per-outcome", "test=1"]
        )
        == 2
    )
    assert "--per-outcome takes trials from sessions given by split" in capsys.readouterr().out


def test_per_outcome_can_come_from_the_config_file(tmp_path, slip, mixed):
    config = tmp_path / "build.toml"
    config.write_text("[split]\nper_outcome = {plant = 1}\n")
    out = tmp_path / "cfg"
    args = ["dataset", "build", "--train", str(slip), "--plant", str(mixed), "--out", str(out)]
    assert main([*args, "--config", str(config), "--workers", "1"]) == 0
    m = datasets.load(out).manifest
    assert m["splits"]["plant"]["outcomes"] == {"failed_grasp": 1, "successful_pick": 1}
    config.write_text('[split]\nper_outcome = {plant = "all"}\n')
    assert main([*args, "--config", str(config), "--overwrite"]) == 2
