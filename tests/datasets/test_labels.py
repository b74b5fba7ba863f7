"""Label sidecars, the automatic labeller against the simulator's truth, review, plots."""

import json

import numpy as np
import pytest

from datasets.autolabel import AutoLabelConfig, propose
from datasets.commands.label import THRESHOLD_HELP
from datasets.errors import LabelError
from datasets.labelling import label_session
from datasets.labels import TrialLabels, file_sha256, label_path, read_labels
from datasets.plots import GYRO_PANEL, trial_figure
from datasets.score import SessionScore
from datasets.trialdata import read_trial
from rig_suite.cli import main
from tests.datasets_sessions import copy_session, session


@pytest.fixture(scope="module")
def slip(tmp_path_factory):
    return session(tmp_path_factory.getbasetemp(), "slip")


@pytest.fixture(scope="module")
def pick(tmp_path_factory):
    return session(tmp_path_factory.getbasetemp(), "pick")


@pytest.fixture(scope="module")
def scores(slip, pick):
    return SessionScore([r.score for s in (slip, pick) for r in label_session(s, score=True)])


SAMPLE_S = 1 / 150  # one /board sample


def test_automatic_labels_agree_with_the_truth_on_99_99_percent_of_samples(scores):
    # what the README claims for the simulated rig
    assert len(scores.trials) == 8
    assert scores.agreement >= 0.9999
    assert min(s.agreement for s in scores.trials) >= 0.999
    assert scores.outcome_mismatches == 0


def test_separation_and_failure_times_are_exact_to_the_sample(scores):
    # the sessions hold both endings, or the check below would be empty
    assert {s.true_outcome for s in scores.trials} >= {"failed_grasp", "successful_pick"}
    assert scores.max_error_s("separation_error_s") <= SAMPLE_S
    assert scores.max_error_s("failure_error_s") <= SAMPLE_S


def test_every_true_slip_longer_than_100_ms_is_found(scores):
    assert scores.slips_required >= 3
    assert scores.slips_found == scores.slips_required


def test_the_labeller_never_needs_the_truth(slip):
    path = slip / "trial-0001.mcap"
    without = propose(read_trial(path, truth=False), file_sha256(path))
    with_truth = propose(read_trial(path, truth=True), file_sha256(path))
    assert without.same_events(with_truth)
    assert read_labels(slip, 1).same_events(without)


def test_per_sample_class_follows_the_events_by_one_rule():
    labels = TrialLabels(1, "t.mcap", "x", slips=[(100, 200), (300, 400)], failure_ns=400)
    t = np.array([0, 99, 100, 199, 200, 300, 399, 400, 1000])
    names = np.array(["no_slip", "slip", "failed_grasp", "successful_pick"])[labels.classes(t)]
    assert names.tolist() == [
        "no_slip", "no_slip", "slip", "slip", "no_slip", "slip", "slip",
        "failed_grasp", "failed_grasp",
    ]  # fmt: skip
    assert labels.outcome == "failed_grasp" and labels.slipped
    picked = TrialLabels(2, "t.mcap", "x", separation_ns=50)
    assert picked.classes(np.array([49, 50])).tolist() == [0, 3]
    assert TrialLabels(3, "t.mcap", "x").outcome == "no_slip"


@pytest.mark.parametrize(
    "kwargs",
    [
        {"failure_ns": 10, "separation_ns": 20},
        {"slips": [(5, 5)]},
        {"slips": [(0, 10), (5, 20)]},
        {"slips": [(0, 30)], "failure_ns": 20},
    ],
)
def test_inconsistent_labels_are_refused(kwargs):
    with pytest.raises(LabelError):
        TrialLabels(1, "t.mcap", "x", **kwargs)


def test_a_label_file_is_versioned_and_says_who_and_how(slip):
    d = json.loads(label_path(slip, 1).read_text())
    assert d["schema"] == "rig-labels/1"
    assert d["revision"] == 1 and d["source"] == "auto" and d["labeller"] == "auto"
    assert d["created"] and d["class_rule"]
    assert d["method"]["params"] == AutoLabelConfig().as_dict()
    assert d["file_sha256"] == file_sha256(slip / "trial-0001.mcap")
    assert d["outcome"] in ("failed_grasp", "successful_pick", "no_slip")


def test_labelling_again_with_the_same_settings_changes_nothing(tmp_path, slip, capsys):
    work = copy_session(slip, tmp_path)
    before = label_path(work, 1).read_bytes()
    assert main(["label", str(work)]) == 0
    assert "unchanged, revision 1" in capsys.readouterr().out
    assert label_path(work, 1).read_bytes() == before


def test_reviewed_labels_are_never_overwritten_by_automatic_ones(tmp_path, slip, capsys):
    work = copy_session(slip, tmp_path)
    auto = read_labels(work, 1)
    failure_s = (auto.failure_ns - auto.trial_start_ns) / 1e9 + 0.1
    assert (
        main(
            [
                "label",
                "review",
                str(work),
                "--trial",
                "1",
                "--reviewer",
                "Ada Lovelace",
                "--failure",
                f"{failure_s:.3f}",
                "--slip",
                "1.0:1.5",
            ]
        )  # fmt: skip
        == 0
    )
    reviewed = read_labels(work, 1)
    assert reviewed.source == "reviewed" and reviewed.labeller == "Ada Lovelace"
    assert reviewed.revision == 2 and reviewed.history[0]["source"] == "auto"
    assert reviewed.slips == [
        (auto.trial_start_ns + 1_000_000_000, auto.trial_start_ns + 1_500_000_000)
    ]
    on_disk = label_path(work, 1).read_bytes()
    capsys.readouterr()
    assert main(["label", str(work), "--ir-slip-rate", "30"]) == 0
    out = capsys.readouterr().out
    assert "kept the labels reviewed by Ada Lovelace" in out
    assert label_path(work, 1).read_bytes() == on_disk
    # the other trials took the new threshold
    assert read_labels(work, 2).method["params"]["ir_slip_rate"] == 30.0
    assert read_labels(work, 2).revision == 2


def test_a_reviewer_can_reject_a_trial(tmp_path, slip):
    work = copy_session(slip, tmp_path)
    review = ["label", "review", str(work), "--trial", "2", "--reviewer", "Ada"]
    assert main([*review, "--reject", "fruit bruised"]) == 0
    labels = read_labels(work, 2)
    assert labels.qa == "fail" and labels.note == "fruit bruised"


def test_every_threshold_has_a_flag_and_a_config_file_sets_them(tmp_path, slip, capsys):
    assert set(THRESHOLD_HELP) == set(AutoLabelConfig.__dataclass_fields__)
    work = copy_session(slip, tmp_path)
    config = tmp_path / "label.toml"
    config.write_text("[label]\nempty_force_n = 0.3\nslope_samples = 11\n")
    assert main(["label", str(work), "--config", str(config), "--min-slip-s", "0.04"]) == 0
    params = read_labels(work, 1).method["params"]
    assert params["empty_force_n"] == 0.3 and params["slope_samples"] == 11
    assert params["min_slip_s"] == 0.04
    config.write_text("[label]\nno_such_threshold = 1\n")
    capsys.readouterr()
    assert main(["label", str(work), "--config", str(config)]) == 2
    out = capsys.readouterr().out
    assert "unknown labeller setting(s)" in out and "no_such_threshold" in out


def test_score_prints_agreement_event_errors_and_slips(slip, capsys):
    assert main(["label", str(slip), "--score"]) == 0
    out = capsys.readouterr().out
    assert "agreement" in out and "failure error median" in out and "slips > 100 ms found" in out


def test_plot_writes_one_png_per_trial(tmp_path, pick, capsys):
    assert main(["label", "plot", str(pick), "--trial", "1", "--out", str(tmp_path)]) == 0
    png = tmp_path / "trial-0001.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert str(png) in capsys.readouterr().out


def test_the_plot_draws_each_imus_z_rate_less_its_median_where_its_shocks_do_not_set_the_axis(
    pick,
):
    trial = read_trial(next(pick.glob("trial-*.mcap")), truth=True)
    fig = trial_figure(trial, None)
    (ax,) = [a for a in fig.axes if a.get_ylabel() == GYRO_PANEL]
    drawn = {line.get_label(): line.get_ydata() for line in ax.get_lines()}
    rates = np.degrees(trial.board["gyro"][:, :, 2])
    offsets_off = rates - np.median(rates, axis=0)
    for i, name in enumerate(("IMU 0, left finger", "IMU 1, right finger", "IMU 2, body")):
        np.testing.assert_allclose(drawn[name], offsets_off[:, i], rtol=1e-6)
    low, high = ax.get_ylim()
    bulk_low, bulk_high = np.percentile(offsets_off, [2, 98])
    assert low < bulk_low and bulk_high < high  # the bulk is in view, with a margin
    assert high - low < (bulk_high - bulk_low) * 2.0 + 1.0  # and not flattened by a shock
    assert np.abs(offsets_off).max() > max(-low, high)  # which would have set the axis
    # a board whose body IMU never answered, and whose fingers' missed some samples
    trial.board["gyro"][:, 2, :] = np.nan
    trial.board["gyro"][::7, :2, :] = np.nan
    fig = trial_figure(trial, None)
    (ax,) = [a for a in fig.axes if a.get_ylabel() == GYRO_PANEL]
    drawn = {line.get_label(): line.get_ydata() for line in ax.get_lines()}
    known = np.isfinite(drawn["IMU 0, left finger"])
    assert known.sum() == len(known) - len(known[::7])
    assert not np.isfinite(drawn["IMU 2, body"]).any()
    assert abs(np.median(drawn["IMU 0, left finger"][known])) < 1e-9
    assert np.isfinite(ax.get_ylim()).all()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["label", "/nonexistent/session"], "not a session folder"),
        (["label", "review", "SESSION", "--trial", "1"], "needs --reviewer NAME"),
        (["label", "SESSION", "--trial", "99"], "no finished trial 99"),
        (["label", "SESSION", "--slope-samples", "1"], "slope_samples must be at least 3"),
        (["label", "a", "b", "c"], "give `rig label SESSION`"),
    ],
)
def test_bad_label_commands_say_what_is_wrong_in_one_line(slip, capsys, args, message):
    args = [str(slip) if a == "SESSION" else a for a in args]
    assert main(args) == 2
    out = capsys.readouterr().out.strip()
    assert message in out and len(out.splitlines()) == 1


def test_a_crashed_trial_is_named_not_labelled(tmp_path, slip, capsys):
    work = copy_session(slip, tmp_path)
    (work / "trial-0005.mcap.partial").write_bytes(b"\x89MCAP0\r\n")
    assert main(["label", str(work)]) == 0
    out = capsys.readouterr().out
    assert "trial 0005: crashed mid-trial (only a .partial), not labelled" in out
    assert not label_path(work, 5).exists()
