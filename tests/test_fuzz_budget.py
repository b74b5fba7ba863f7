"""CI's short budget of the parser fuzzing that `bench/fuzz_parsers.py` runs at 10^6."""

import platform
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench" / "fuzz_parsers.py"


def _atheris_runs() -> int:
    if sys.platform != "linux" or platform.machine() != "x86_64":
        return 0  # atheris ships libFuzzer wheels for Linux x86_64 only (pyproject says so)
    import atheris  # noqa: F401 - installed by the dev extra here: its absence is a failure

    return 20_000


@pytest.mark.parametrize("budget", [(4_000, 60)])
def test_a_short_fuzz_finds_no_crash_and_accepts_nothing_corrupt(budget):
    board, files = budget
    runs = _atheris_runs()
    args = [sys.executable, str(BENCH), "--board", str(board), "--files", str(files)]
    done = subprocess.run(
        [*args, "--atheris", str(runs)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stdout + done.stderr[-2000:]
    lines = done.stdout.splitlines()
    board_line = next(line for line in lines if line.startswith("board frames:"))
    assert f"inputs {board}," in board_line and "crashes 0, corrupt frames accepted 0" in board_line
    files_line = next(line for line in lines if line.startswith("trial files:"))
    assert "crashes 0, corrupt files accepted (CRCs only) 0" in files_line
    assert "corrupt files accepted (journal sha256) 0" in files_line
    if runs:  # every coverage-guided run finished, and none raised outside FrameError
        line = next(line for line in lines if line.startswith("atheris, board frames:"))
        assert f"runs {runs}, crashes 0, corrupt frames accepted 0," in line, done.stdout
