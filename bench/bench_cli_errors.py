"""How long a user waits for the answer to a mistake: `rig analyze` errors against `rig --help`.

    .venv/bin/python bench/bench_cli_errors.py [--repeats 7] [--before OTHER/.venv/bin/rig]

Each command runs as a fresh process (the real start-up: the interpreter, the imports,
the checks); the figure is the median wall time of `--repeats` runs, and the ratio is
against `rig --help` measured in the same run, the least a command can cost. With
`--before RIG` every case runs with that `rig` too (another checkout: the commit before
a change), in the same run.
"""

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RIG = str(Path(sys.executable).with_name("rig"))


def wall(rig: str, args: list[str], repeats: int) -> tuple[float, int]:
    times, code = [], 0
    for _ in range(repeats):
        start = time.perf_counter()
        code = subprocess.run([rig, *args], capture_output=True).returncode
        times.append(time.perf_counter() - start)
    return statistics.median(times), code


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--before", help="another checkout's rig executable, run alongside")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "ds"
        data.mkdir()
        (data / "manifest.json").write_text('{"splits": {"train": {"trials": 1, "classes": {}}}}')
        full = Path(tmp) / "full"
        full.mkdir()
        (full / "x").write_text("")
        cases = {
            "rig --help (baseline)": ["--help"],
            "train: no such dataset": ["analyze", "train", "--dataset", "/no", "--sensors", "imu",
                                       "--out", str(Path(tmp) / "m")],
            "train: unknown sensor": ["analyze", "train", "--dataset", str(data), "--sensors",
                                      "smell", "--out", str(Path(tmp) / "m")],
            "train: --out not empty": ["analyze", "train", "--dataset", str(data), "--sensors",
                                       "imu", "--out", str(full)],
            "evaluate: not a model": ["analyze", "evaluate", str(full), "--dataset", str(data)],
            "ablation: --folds 1": ["analyze", "ablation", "--dataset", str(data), "--folds", "1"],
            "combos: no test split": ["analyze", "combos", "--dataset", str(data)],
        }  # fmt: skip
        base = None
        for name, argv in cases.items():
            seconds, code = wall(RIG, argv, args.repeats)
            base = base or seconds
            line = f"{name:<26} {seconds:6.3f} s  {seconds / base:4.2f}x  exit {code}"
            if args.before:
                then, then_code = wall(args.before, argv, args.repeats)
                line += f"   before: {then:6.3f} s  {then / base:5.2f}x  exit {then_code}"
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
