"""A catalogue of a user's mistakes and of damaged sessions, run against every command.

Each case runs the `rig` command line in-process on a shared world of sessions, a
dataset and a model, and asserts what a user sees: the exit code (2 for a mistake, 1 for
a fault found at run time), the line that names the thing and says what to do, no
traceback, and that no file of the world changed, appeared or went (every file's sha256
before and after).

Tests run as root here, and root passes every permission check: a read-only folder is
`chmod a-w`, which the suite itself refuses to write into (rig/folders.py); what root
cannot show — a permission error raised by the kernel — is covered by the command
line's one-line answer to any OSError (test_an_unforeseen_os_error_is_one_line).
"""

import errno
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from acquisition import open_session
from datasets.build import BuildConfig, build_dataset
from rig_suite.cli import main
from tests.datasets_sessions import copy_session, session

READ_ONLY = 0o555


def _tree(root: Path) -> dict[str, str]:
    out = {}
    for p in sorted(Path(root).rglob("*")):
        if p.is_file():
            out[str(p.relative_to(root))] = hashlib.sha256(p.read_bytes()).hexdigest()
        elif p.is_dir():
            out[str(p.relative_to(root)) + "/"] = oct(p.stat().st_mode & 0o777)
    return out


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """Sessions (good and damaged), a dataset, a model folder and odd paths, made once."""
    base = tmp_path_factory.getbasetemp()
    root = tmp_path_factory.mktemp("world")
    w = {"root": root}
    slip, pick = session(base, "slip"), session(base, "pick")
    w["slip"] = copy_session(slip, root / "good")
    w["pick"] = copy_session(pick, root / "good")

    def damaged(name: str, change) -> Path:
        path = copy_session(slip, root / name)
        change(path)
        return path

    def overwrite_4k(path: Path) -> None:
        trial = path / "trial-0002.mcap"
        with open(trial, "r+b") as f:
            f.seek(trial.stat().st_size // 2)
            f.write(bytes(range(256)) * 16)

    def truncate(path: Path) -> None:
        trial = path / "trial-0002.mcap"
        data = trial.read_bytes()
        trial.write_bytes(data[: len(data) * 2 // 3])

    def newer_schema(path: Path) -> None:
        record = json.loads((path / "session.json").read_text())
        record["schema_version"] = 7
        (path / "session.json").write_text(json.dumps(record))

    def wrong_label_schema(path: Path) -> None:
        file = path / "labels" / "trial-0001.json"
        labels = json.loads(file.read_text())
        labels["schema"] = "rig-labels/9"
        file.write_text(json.dumps(labels))

    def crashed_poisoned(path: Path) -> None:
        # trial 4 crashed mid-recording, and an old resume on a full disk left a 0-byte copy
        finished = path / "trial-0004.mcap"
        data = finished.read_bytes()
        finished.unlink()
        (path / "trial-0004.mcap.partial").write_bytes(data[: len(data) // 2])
        (path / "trial-0004.recovered.mcap").write_bytes(b"")

    w["overwritten"] = damaged("overwritten", overwrite_4k)
    w["truncated"] = damaged("truncated", truncate)
    w["no_journal"] = damaged("no-journal", lambda p: (p / "journal.jsonl").unlink())
    w["no_journal_corrupt"] = damaged(
        "no-journal-corrupt", lambda p: ((p / "journal.jsonl").unlink(), overwrite_4k(p))
    )
    w["newer"] = damaged("newer", newer_schema)
    w["bad_json"] = damaged("bad-json", lambda p: (p / "session.json").write_text("{not json"))
    w["label_schema"] = damaged("label-schema", wrong_label_schema)
    w["crashed"] = damaged("crashed", crashed_poisoned)
    w["read_only"] = damaged("read-only", lambda p: None)
    w["two_trials"] = damaged(
        "two-trials", lambda p: [(p / f"trial-000{n}.mcap").unlink() for n in (3, 4)]
    )
    w["crashed_read_only"] = damaged("crashed-read-only", crashed_poisoned)

    data = root / "data"
    w["dataset"] = data / "ab"
    build_dataset(w["dataset"], [slip, pick], config=BuildConfig(seed=1, fractions=(0.5, 0.5, 0)))
    w["model"] = root / "models" / "m"
    w["model"].mkdir(parents=True)
    (w["model"] / "model.json").write_text(json.dumps({"format": "rig-model/1"}))
    w["not_empty"] = root / "not-empty"
    w["not_empty"].mkdir()
    (w["not_empty"] / "keep.txt").write_text("mine\n")
    w["a_file"] = root / "a-file.txt"
    w["a_file"].write_text("not a folder\n")
    w["locked"] = root / "locked"
    w["locked"].mkdir()
    w["bad_rig"] = root / "bad-rig.toml"
    w["bad_rig"].write_text('name = "x"\n[qa]\nmin_free_disk_mb = "lots"\n[board]\nport = 3\n')
    w["bad_toml"] = root / "bad.toml"
    w["bad_toml"].write_text("[arm\nip = 1\n")
    locked = [w["locked"], w["read_only"], w["read_only"] / "labels", w["crashed_read_only"]]
    for folder in locked:
        folder.chmod(READ_ONLY)
    yield w
    for folder in locked:
        folder.chmod(0o755)


def _run(argv: list[str], capsys) -> tuple[int, list[str], str]:
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    text = captured.out + captured.err
    return code, [line for line in text.splitlines() if line.strip()], text


# (id, argv with {placeholders} from the world, exit code, what the error line says)
MISTAKES = [
    (
        "study --sessions 0",
        "study --protocol slip --sessions 0 --n 1 --out {root}/st",
        2,
        "--sessions and --n",
    ),
    ("study --n -3", "study --protocol slip --sessions 1 --n -3 --out {root}/st", 2, "at least 1"),
    (
        "study --jobs 0",
        "study --protocol slip --sessions 1 --n 1 --jobs 0 --out {root}/st",
        2,
        "--jobs",
    ),
    (
        "study unknown protocol",
        "study --protocol slipp --sessions 1 --n 1 --out {root}/st",
        2,
        "slipp",
    ),
    ("study no --protocol", "study --sessions 1 --n 1", 2, "--protocol"),
    ("run --n 0", "run --protocol slip --n 0 --out {root}/o", 2, "--n must be at least 1"),
    ("run --seed -1", "run --protocol slip --n 1 --seed -1 --out {root}/o", 2, "--seed is a"),
    ("run --n x", "run --protocol slip --n x", 2, "argument --n: invalid int value"),
    ("run no --n", "run --protocol slip", 2, "--protocol and --n are needed"),
    ("run unknown protocol", "run --protocol slipp --n 1 --out {root}/o", 2, "slipp"),
    ("run --out read-only", "run --protocol slip --n 1 --out {locked}", 2, "is not writable"),
    ("run --out under read-only", "run --protocol slip --n 1 --out {locked}/s", 2, "not writ"),
    ("run --out a file", "run --protocol slip --n 1 --out {a_file}", 2, "is a file"),
    ("run --out a session", "run --protocol slip --n 1 --out {slip}", 2, "is itself a session"),
    ("run --rig missing", "run --protocol slip --n 1 --rig {root}/no.toml --out {root}/o", 2, ""),
    ("run --rig not toml", "run --protocol slip --n 1 --rig {bad_toml} --out {root}/o", 2, ""),
    (
        "run --rig bad keys",
        "run --protocol slip --n 1 --rig {bad_rig} --out {root}/o",
        2,
        "qa.min_free_disk_mb",
    ),
    ("run --sim --wire-sim", "run --protocol slip --n 1 --sim --wire-sim", 2, "give one"),
    ("resume not a session", "run --resume {root}", 2, "is not a session folder"),
    ("resume with --n", "run --resume {slip} --n 3", 2, "drop --n"),
    ("resume newer schema", "run --resume {newer}", 2, "newer than this suite reads"),
    ("resume bad session.json", "run --resume {bad_json}", 2, "is not valid JSON"),
    ("resume read-only", "run --resume {read_only}", 2, "cannot be resumed"),
    ("resume read-only crash", "run --resume {crashed_read_only}", 2, "cannot be resumed"),
    ("protocols extra", "protocols slip", 2, "unrecognized arguments"),
    ("inspect not a session", "inspect {root}", 2, "is not a session folder"),
    ("inspect newer schema", "inspect {newer}", 2, "newer than this suite reads"),
    ("inspect bad json", "inspect {bad_json}", 2, "is not valid JSON"),
    ("recover not a session", "recover {a_file}", 2, "not a session folder"),
    ("recover read-only", "recover {crashed_read_only}", 2, "read-only"),
    ("check --rig missing", "check --rig {root}/no.toml", 2, "no.toml"),
    ("check --rig bad keys", "check --rig {bad_rig}", 2, "qa.min_free_disk_mb"),
    ("calibrate sim board", "calibrate imu", 2, "no real sensor board to calibrate"),
    ("calibrate --seconds 0", "calibrate imu --wire-sim --seconds 0", 2, "--seconds"),
    ("calibrate what", "calibrate gyro", 2, "invalid choice"),
    ("sim unknown", "sim camera", 2, "invalid choice"),
    ("sim xarm not loopback", "sim xarm --host 10.1.2.3", 2, "only to loopback"),
    ("sim xarm port", "sim xarm --host 127.0.0.9 --control-port 70000", 2, "--control-port"),
    ("sim board seed", "sim board --seed -1", 2, "--seed"),
    ("sim board rate", "sim board --rate 0", 2, "--rate"),
    ("sim board corrupt", "sim board --corrupt 2", 2, "--corrupt"),
    ("label not a session", "label {root}", 2, "is not a session folder"),
    ("label trial 99", "label {slip} --trial 99", 2, "no finished trial 99"),
    ("label two sessions", "label {slip} {pick}", 2, "give `rig label SESSION`"),
    ("label review opts", "label {slip} --failure 3", 2, "go with `rig label review"),
    ("label wrong schema", "label {label_schema}", 2, "labels/trial-0001.json"),
    ("label read-only", "label {read_only}", 2, "not writable"),
    ("serve not a session", "label serve {root}", 2, "is not a session folder"),
    ("serve bad port", "label serve {slip} --port 70000", 2, "cannot listen on 127.0.0.1:70000"),
    ("review no reviewer", "label review {slip} --trial 1", 2, "needs --reviewer"),
    (
        "review after the end",
        "label review {slip} --trial 1 --reviewer Ada --failure 400",
        2,
        "the failure at 400 s is outside the trial",
    ),
    (
        "review before the start",
        "label review {slip} --trial 1 --reviewer Ada --failure -2",
        2,
        "the failure at -2 s is outside the trial",
    ),
    ("review nan", "label review {slip} --trial 1 --reviewer Ada --separation nan", 2, "nan"),
    ("review reversed", "label review {slip} --trial 1 --reviewer Ada --slip 3:2", 2, "END"),
    (
        "review overlap",
        "label review {slip} --trial 1 --reviewer Ada --slip 1:3 --slip 2:4",
        2,
        "overlap",
    ),
    (
        "review slip past failure",
        "label review {slip} --trial 1 --reviewer Ada --failure 2 --slip 1:3",
        2,
        "runs past the failure",
    ),
    (
        "review corrupt file",
        "label review {overwritten} --trial 2 --reviewer Ada",
        2,
        "trial-0002.mcap is corrupt",
    ),
    ("plot --out read-only", "label plot {slip} --out {locked}", 2, "is not writable"),
    ("plot --out a file", "label plot {slip} --out {a_file}", 2, "is a file"),
    ("dataset no sessions", "dataset build --out {root}/d", 2, "give at least one session"),
    ("dataset --out not empty", "dataset build {slip} --out {not_empty}", 2, "is not empty"),
    ("dataset --out read-only", "dataset build {slip} --out {locked}", 2, "not writable"),
    ("dataset --seed -1", "dataset build {slip} --seed -1 --out {root}/d", 2, "seed"),
    ("dataset fractions", "dataset build {slip} --fractions .5 .5 .5 --out {root}/d", 2, "sum"),
    (
        "dataset empty split",
        "dataset build {two_trials} --skip-bad --out {root}/d",
        2,
        "the test split would hold 0 of the 2 usable trials",
    ),
    ("dataset corrupt", "dataset build {overwritten} --out {root}/d", 2, "sha256 differs"),
    ("dataset --train --seed", "dataset build --train {slip} --seed 3 --out {root}/d", 2, "seed"),
    ("analyze no action", "analyze", 2, "give an action"),
    ("train no dataset", "analyze train --dataset {root}/no --sensors imu --out {root}/m", 2, ""),
    (
        "train bad sensor",
        "analyze train --dataset {dataset} --sensors imu+smell --out {root}/m",
        2,
        "smell",
    ),
    (
        "train --out not empty",
        "analyze train --dataset {dataset} --sensors imu --out {not_empty}",
        2,
        "is not empty",
    ),
    (
        "train --out read-only",
        "analyze train --dataset {dataset} --sensors imu --out {locked}",
        2,
        "not writable",
    ),
    (
        "train --jobs 0",
        "analyze train --dataset {dataset} --sensors imu --out x --jobs 0",
        2,
        "jobs",
    ),
    ("train --trees 0", "analyze train --dataset {dataset} --sensors imu --out x --trees 0", 2, ""),
    ("train --seed -1", "analyze train --dataset {dataset} --sensors imu --out x --seed -1", 2, ""),
    ("train both", "analyze train --dataset {dataset} --sensors imu --out x --model both", 2, ""),
    ("evaluate no model", "analyze evaluate {root} --dataset {dataset}", 2, "is not a model"),
    (
        "evaluate unknown split",
        "analyze evaluate {model} --dataset {dataset} --split tset",
        2,
        "has no 'tset' split",
    ),
    (
        "evaluate empty split",
        "analyze evaluate {model} --dataset {dataset} --split test",
        2,
        "the test split of",
    ),
    ("ablation --folds 1", "analyze ablation --dataset {dataset} --folds 1", 2, "--folds"),
    ("combos bad sensor", "analyze combos --dataset {dataset} --sensors imu+x", 2, "sensor(s) x;"),
    ("combos no test", "analyze combos --dataset {dataset}", 2, "the test split of"),
]


@pytest.mark.parametrize(
    ("argv", "code", "says"), [c[1:] for c in MISTAKES], ids=[c[0] for c in MISTAKES]
)
def test_a_mistake_is_one_line_and_changes_nothing(world, capsys, argv, code, says):
    args = [part.format(**world) for part in argv.split()]
    before = _tree(world["root"])
    got, lines, text = _run(args, capsys)
    assert "Traceback" not in text
    assert got == code, text
    errors = [line for line in lines if "error:" in line]
    assert len(errors) == 1 and lines[0] in errors, text  # the first thing said, said once
    assert says in text.replace("\n", " "), text
    assert _tree(world["root"]) == before


def test_the_catalogue_covers_every_command():
    from rig_suite.cli import COMMANDS

    covered = {c[1].split()[0] for c in MISTAKES}
    assert covered == {c.name for c in COMMANDS}
    assert len(MISTAKES) >= 40


# damaged sessions: a report, not one line; exit 1 where a trial has no good attempt


def _state_lines(lines: list[str]) -> dict[str, str]:
    return {line.split(":")[0]: line for line in lines if line.startswith("trial-")}


@pytest.mark.parametrize("damage", ["overwritten", "truncated"])
def test_inspect_names_a_corrupt_file_and_goes_on(world, capsys, damage):
    before = _tree(world["root"])
    code, lines, text = _run(["inspect", world[damage]], capsys)
    assert code == 1 and "Traceback" not in text
    states = _state_lines(lines)
    assert "corrupt" in states["trial-0002.mcap"]
    for good in ("trial-0001.mcap", "trial-0003.mcap", "trial-0004.mcap"):
        assert states[good].startswith(f"{good}: good;"), text
    assert "3 of 4 trials complete and passed QA; to record again: 2" in text
    assert f"rig run --resume {world[damage]}" in text.replace("\n", "")
    assert _tree(world["root"]) == before


def test_label_refuses_a_corrupt_file_and_labels_the_others(world, capsys):
    before = _tree(world["root"])
    code, lines, text = _run(["label", world["overwritten"]], capsys)
    assert code == 1 and "Traceback" not in text
    assert any(
        line.startswith("trial 0002: trial-0002.mcap is corrupt: its sha256 differs")
        for line in lines
    ), text
    assert sum("— unchanged" in line for line in lines) == 3  # the others, as labelled before
    assert _tree(world["root"]) == before  # the corrupt trial's labels kept as they were


def test_without_a_journal_the_crcs_still_find_damage(world, capsys):
    code, _, text = _run(["inspect", world["no_journal"]], capsys)
    assert code == 0 and "has no journal.jsonl" in text
    assert "4 of 4 trials complete and passed QA" in text
    code, lines, text = _run(["inspect", world["no_journal_corrupt"]], capsys)
    assert code == 1 and "Traceback" not in text
    line = _state_lines(lines)["trial-0002.mcap"]
    assert "corrupt, its MCAP structure is damaged" in line or "CRC" in line, line


def test_a_poisoned_recovery_is_shown_and_recovered_again(world, capsys, tmp_path):
    code, lines, text = _run(["inspect", world["crashed"]], capsys)
    assert code == 1
    line = _state_lines(lines)["trial-0004.mcap.partial"]
    assert "trial-0004.recovered.mcap is empty (0 bytes)" in line and "rig recover" in line
    target = copy_session(world["crashed"], tmp_path)
    code, lines, text = _run(["recover", target], capsys)
    assert code == 0, text
    assert (target / "trial-0004.recovered.mcap.unreadable").stat().st_size == 0  # kept
    code, lines, text = _run(["inspect", target], capsys)
    assert (
        "recovered as trial-0004.recovered.mcap" in _state_lines(lines)["trial-0004.mcap.partial"]
    )
    kinds = [e["kind"] for e in open_session(target).journal.entries()][-2:]
    assert kinds == ["recovered_file_set_aside", "trial_recovered"]


def test_resume_on_a_full_disk_refuses_before_touching_anything(world, capsys, monkeypatch):
    before = _tree(world["root"])
    real = shutil.disk_usage
    monkeypatch.setattr(shutil, "disk_usage", lambda p: real(p)._replace(free=100_000))
    code, lines, text = _run(["run", "--resume", world["crashed"]], capsys)
    assert code == 2 and "Traceback" not in text and len(lines) == 1, text
    assert "not enough space to resume" in lines[0] and "MB to recover 1 crashed trial" in lines[0]
    assert "the 200 MB a trial needs ([qa] min_free_disk_mb)" in lines[0]  # the key as it is
    code, lines, text = _run(["recover", world["crashed"]], capsys)
    assert code == 2 and "not enough space to recover 1 crashed trial" in text
    assert _tree(world["root"]) == before


def test_an_unforeseen_os_error_is_one_line(world, capsys, monkeypatch):
    import acquisition.commands.inspect as inspect

    def full(*_args):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "journal.jsonl")

    monkeypatch.setattr(inspect, "inspect_session", full)
    code, lines, text = _run(["inspect", world["slip"]], capsys)
    assert code == 1 and len(lines) == 1 and "Traceback" not in text
    assert (
        lines[0] == "error: journal.jsonl: No space left on device; free some space and try again"
    )


def test_analyze_answers_a_mistake_without_importing_its_models(world):
    code = (
        "import sys; from rig_suite.cli import main; "
        f"c = main(['analyze', 'train', '--dataset', {str(world['dataset'])!r}, '--sensors', "
        f"'imu', '--out', {str(world['not_empty'])!r}]); "
        "print(c, sorted(m for m in ('sklearn', 'torch', 'pandas', 'pyarrow') if m in sys.modules))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    )
    assert done.stdout.splitlines()[-1] == "2 []", done.stdout


def test_check_without_the_hardware_prints_its_table_and_no_sdk_chatter(tmp_path, capfd):
    """The lab's rig file with nothing there (its arm on a loopback address nobody serves)."""
    lab = (Path(__file__).resolve().parents[1] / "rigs" / "lab.toml").read_text()
    assert 'ip = "192.168.1.200"' in lab
    rig = tmp_path / "lab.toml"
    rig.write_text(lab.replace('ip = "192.168.1.200"', 'ip = "127.0.0.9"'))
    assert main(["check", "--rig", str(rig)]) == 1
    captured = capfd.readouterr()
    out = captured.out + captured.err
    assert "[SDK]" not in out and "SDK_VERSION" not in out and "not connected" in out
    lines = [line for line in captured.out.splitlines() if line.strip()]
    assert lines[0] == f"rig: {rig}" and lines[1].strip() == "rig check: lab"  # the table next
    assert lines[-1] == "6 devices failed: fix them before `rig run`"
    assert "call connect()" not in out
