"""The `rig` command as a user meets it: one clear line for bad input, nothing touched."""

import hashlib
from pathlib import Path

import pytest

from rig_suite.cli import main

LAB = Path(__file__).parents[1] / "rigs" / "lab.toml"


def _tree(path: Path) -> dict[str, str]:
    return {
        str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(path.rglob("*"))
        if p.is_file()
    }


def test_protocols_lists_slip_and_pick(capsys):
    assert main(["protocols"]) == 0
    out = capsys.readouterr().out
    assert "slip" in out and "pick" in out


def test_run_on_the_builtin_sim_says_so_first_and_ends_with_the_summary(tmp_path, capsys):
    assert (
        main(["run", "--protocol", "slip", "--n", "2", "--seed", "7", "--out", str(tmp_path)]) == 0
    )
    lines = capsys.readouterr().out.splitlines()
    assert "built-in simulated rig" in lines[0]
    # piped, where no bar can redraw, it logs each trial's pull and end as they come
    steps = [line for line in lines if line.startswith("trial ") and ": " in line]
    assert steps[0] == "trial 1/2: pulling" and steps[2] == "trial 2/2: pulling"
    assert steps[1].startswith("trial 1/2: complete, ") and steps[1].endswith(" s")
    assert steps[3].startswith("trial 2/2: complete, ") and len(steps) == 4
    assert any("session summary" in line for line in lines)
    session = next(tmp_path.iterdir())
    assert lines[-1] == f"session: {session}"
    assert sorted(p.name for p in session.glob("trial-*")) == ["trial-0001.mcap", "trial-0002.mcap"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--protocol", "grasp", "--n", "3"],
            "unknown protocol 'grasp'; known protocols: "
            "mixed, mixed-grips, pick, pick-assist, plant, plant-mixed, slip",
        ),
        (["--protocol", "slip", "--n", "0"], "--n must be at least 1"),
        (["--protocol", "slip", "--n", "3", "--rig", "missing.toml"], "cannot read rig file"),
    ],
)
def test_bad_input_gets_one_clear_line_and_exit_2(tmp_path, capsys, args, message):
    assert main(["run", *args, "--out", str(tmp_path / "out")]) == 2
    out = capsys.readouterr().out
    assert message in out
    assert not (tmp_path / "out").exists()


def test_a_rig_file_with_typos_lists_every_problem(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(LAB.read_text().replace("ip =", "ipp =").replace("[pull]\n", "[pul]\n"))
    assert (
        main(
            [
                "run",
                "--protocol",
                "slip",
                "--n",
                "1",
                "--rig",
                str(bad),
                "--out",
                str(tmp_path / "out"),
            ]
        )
        == 2
    )
    out = capsys.readouterr().out
    assert "arm.ipp: unknown key (did you mean 'ip'?)" in out
    assert "arm.ip: missing" in out
    assert "pul: unknown key (did you mean 'pull'?)" in out


def test_out_that_is_a_session_is_refused_and_left_untouched(tmp_path, capsys):
    assert (
        main(["run", "--protocol", "pick", "--n", "1", "--seed", "1", "--out", str(tmp_path)]) == 0
    )
    session = next(tmp_path.iterdir())
    before = _tree(tmp_path)
    capsys.readouterr()
    assert main(["run", "--protocol", "pick", "--n", "1", "--out", str(session)]) == 2
    assert "is itself a session" in capsys.readouterr().out
    assert _tree(tmp_path) == before


def test_two_runs_into_the_same_out_never_share_a_folder(tmp_path):
    for _ in range(2):
        assert (
            main(["run", "--protocol", "slip", "--n", "1", "--seed", "5", "--out", str(tmp_path)])
            == 0
        )
    sessions = sorted(tmp_path.iterdir())
    assert len(sessions) == 2
    assert all((s / "trial-0001.mcap").exists() for s in sessions)


def test_dry_run_prints_every_trial_and_records_nothing(tmp_path, capsys):
    assert (
        main(
            [
                "run",
                "--protocol",
                "slip",
                "--n",
                "4",
                "--seed",
                "7",
                "--dry-run",
                "--out",
                str(tmp_path / "out"),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.strip().startswith("│")]
    assert len(rows) == 4
    assert "-180" in rows[0] and "toppra" in rows[0]
    assert "nothing moved" in out
    assert not (tmp_path / "out").exists()


def test_lab_rig_needs_its_hardware_or_sim(tmp_path, capsys):
    assert (
        main(["run", "--protocol", "slip", "--n", "1", "--rig", str(LAB), "--out", str(tmp_path)])
        == 2
    )
    assert "run the simulated rig" in capsys.readouterr().out
    assert (
        main(
            [
                "run",
                "--protocol",
                "slip",
                "--n",
                "1",
                "--rig",
                str(LAB),
                "--sim",
                "--seed",
                "2",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    assert "rigs/lab.toml with every device simulated" in capsys.readouterr().out.splitlines()[0]


def test_a_pull_outside_the_workspace_is_refused_before_anything_moves(tmp_path, capsys):
    small = tmp_path / "small.toml"
    text = (Path(__file__).parents[1] / "rig/rigs/sim.toml").read_text()
    small.write_text(text.replace("x_mm = [120.0, 500.0]", "x_mm = [200.0, 500.0]"))
    assert (
        main(
            [
                "run",
                "--protocol",
                "slip",
                "--n",
                "2",
                "--rig",
                str(small),
                "--out",
                str(tmp_path / "out"),
            ]
        )
        == 2
    )
    out = capsys.readouterr().out
    assert "refusing to move" in out and "outside the workspace [200, 500]" in out
    assert not (tmp_path / "out").exists()


def test_inspect_prints_rates_per_topic(tmp_path, capsys):
    assert (
        main(["run", "--protocol", "pick", "--n", "1", "--seed", "3", "--out", str(tmp_path)]) == 0
    )
    session = next(tmp_path.iterdir())
    capsys.readouterr()
    assert main(["inspect", str(session)]) == 0
    out = capsys.readouterr().out
    board = next(line for line in out.splitlines() if "/board" in line)
    assert "150.00" in board
    assert main(["inspect", str(tmp_path)]) == 2
    assert "is not a session folder" in capsys.readouterr().out


def test_check_reports_every_device_of_the_simulated_rig(capsys):
    assert main(["check"]) == 0
    out = capsys.readouterr().out
    for device in ("arm", "valve", "magnet", "board", "loadcell", "camera", "pressure"):
        assert any(
            line.split("│")[1].strip() == device for line in out.splitlines() if line.count("│") > 3
        )
    assert "150.0 Hz achieved" in out and "every device answered" in out
