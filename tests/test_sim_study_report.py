"""The calibration page of `bench/sim_study.py`: several fits give each cell as their
mean and range and each event count fit by fit; one fit reads as it always did."""

import importlib.util
import json
from pathlib import Path

from analysis.events import EVENTS
from analysis.paper import PAPER_ABLATION
from analysis.sensors import SENSORS

BENCH = Path(__file__).resolve().parents[1] / "bench" / "sim_study.py"
CLASSES = ("no_slip", "slip", "failed_grasp", "successful_pick")


def _study():
    spec = importlib.util.spec_from_file_location("sim_study", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _ablation(f1_by_sensor: dict[str, float]) -> dict:
    """A forest ablation where every class of a sensor scores the same F1 (0–1)."""
    return {
        "models": ["rf"],
        "results": {
            s: {"rf": {"per_class": {c: {"f1": f1} for c in CLASSES}}}
            for s, f1 in f1_by_sensor.items()
        },
    }


def _combos(false_slips_on_test: int) -> dict:
    counts = {e: 0 for e in EVENTS}
    splits = {
        "test": {"events": {"counts": {**counts, "false_slip": false_slips_on_test}}},
        "plant": {"events": {"counts": counts}},
    }
    return {
        "combinations": ["imu+ir"],
        "labels": {"imu+ir": "IMU/IR"},
        "splits": ["test", "plant"],
        "dataset": {"splits": {"test": {"trials": 50, "outcomes": {}}}},
        "results": {"imu+ir": {"rf": {"splits": splits}}},
    }


def _row(text: str, label: str) -> list[str]:
    line = next(line for line in text.splitlines() if line.startswith(f"| {label} |"))
    return [cell.strip() for cell in line.strip("|").split("|")][1:]


def test_three_fits_give_each_cell_as_their_mean_beside_their_range_and_tally_each_fit():
    study = _study()
    # the paper's IMU no slip is 96: fits at 90, 91 and 95 average 92, within 10 points;
    # IR no slip (98) at 80, 90, 85: the mean 85 is not, the second fit is
    fits = [
        _ablation({"imu": 0.90, "ir": 0.80}),
        _ablation({"imu": 0.91, "ir": 0.90}),
        _ablation({"imu": 0.95, "ir": 0.85}),
    ]
    text, tally = study.ablation_section(fits, "val")
    imu, ir = _row(text, "No Slip")[:2]
    assert imu == "**92 [90–95] (96)**"
    assert ir == "85 [80–90] (98)"
    assert "where `sim` is the mean of the fits and `[low–high]` their range" in text
    # the paper's IMU cells are 96, 66, 97, 69 and IR's 98, 83, 100, 85: by the mean
    # (IMU 92, IR 85) 2 + 2 are within 10 points; fit by fit 2 + 2, 2 + 4 (IR at 90) and 2 + 2
    assert tally["rf"] == (4, 8)
    summary = "4 of 8 cells within ±10 points of the paper's by the mean of 3 fits; by fit 4, 6, 4."
    assert summary in text


def test_one_fit_reads_as_a_study_of_one_fit_always_did():
    study = _study()
    text, tally = study.ablation_section([_ablation({"imu": 0.90, "ir": 0.80})], "val")
    assert _row(text, "No Slip")[:2] == ["**90 (96)**", "80 (98)"]
    assert "[" not in text.split("**Random forest**")[1]
    assert "by the mean" not in text and "their range" not in text
    assert tally["rf"][1] == 8


def test_event_counts_are_given_fit_by_fit_in_seed_order():
    study = _study()
    text = study.combos_section([_combos(120), _combos(24), _combos(43)])
    row = next(line for line in text.splitlines() if "| IMU/IR | False Slips |" in line)
    assert row.startswith("| IMU/IR | False Slips | 120/24/43 | 0 (0) | 0/0/0 |")
    assert "each of the 3 fits' count in seed order" in text
    single = study.combos_section([_combos(120)])
    assert "| IMU/IR | False Slips | 120 | 0 (0) | 0 |" in single


def test_the_paper_s_table_covers_every_sensor_the_analysis_knows():
    assert set(PAPER_ABLATION) == set(SENSORS)


def _study_folder(root: Path) -> Path:
    """A study folder with a forest ablation of the validation split and its study.json."""
    out = root / "study"
    (out / "ablation-val").mkdir(parents=True)
    fit: dict = _ablation({s: 0.9 for s in SENSORS}) | {"dataset": {"splits": {}}}
    (out / "ablation-val" / "results.json").write_text(json.dumps(fit))
    meta = {
        "command": "python bench/sim_study.py --out study",
        "commit": "abc1234",
        "date": "2026-12-25 07:00 UTC",
        "seconds": 60.0,
        "seeds": {"train": [1], "val": 2, "test": 3, "plant": 4, "labeller": []},
    }
    (out / "study.json").write_text(json.dumps(meta))
    return out


def test_a_study_s_page_goes_to_its_own_folder_and_the_repository_s_is_written_only_when_named(
    tmp_path, capsys
):
    study = _study()
    out = _study_folder(tmp_path)
    assert study.main(["--out", str(out), "--report-only"]) == 0
    page = (out / "simulation.md").read_text()
    assert "the second half of `docs/simulation.md` in the repository" in page
    assert f"wrote {out / 'simulation.md'}" in capsys.readouterr().out
    # named: a page with a hand-written half keeps it, below the generated one
    doc = tmp_path / "simulation.md"
    doc.write_text(f"old figures\n\n{study.MARKER}\n\nthe world's model, by hand\n")
    assert study.main(["--out", str(out), "--report-only", "--doc", str(doc)]) == 0
    text = doc.read_text()
    assert "old figures" not in text
    assert text.endswith(f"{study.MARKER}\n\nthe world's model, by hand\n")
    assert "is in the second half of this page" in text


def test_the_page_says_which_trials_the_balanced_splits_took(tmp_path):
    study = _study()
    out = _study_folder(tmp_path)
    (out / "data").mkdir()
    manifest = {
        "config": {"split": {"mode": "by_session", "per_outcome": {"plant": 15}}},
        "splits": {"plant": {"trials": 30}},
        "unselected": [{"split": "plant"}] * 28,
    }
    (out / "data" / "manifest.json").write_text(json.dumps(manifest))
    assert study.main(["--out", str(out), "--report-only"]) == 0
    page = (out / "simulation.md").read_text()
    assert "plant: the first 15 failed grasps and 15 successful picks of 58 recorded" in page
