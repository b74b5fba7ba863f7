"""Dataset build speed against just reading the same trial files' messages.

Records the simulated sessions once (the paper's 250 / 50 / 50 trials: half `slip`,
half `pick` in each set, 350 in all) under bench/results/dataset-sessions/, labels them,
then times, in the same run and on the same cores:

- read, 1 process: `TrialFile.messages()` over every topic of every file, decoded;
- read, 2 processes: the same, the files shared between two processes;
- build, 2 workers: `rig dataset build --train … --val … --test …` as a library call.

    .venv/bin/python bench/bench_dataset.py [--trials 350] [--repeat 2]
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from acquisition import open_trial
from datasets.build import BuildConfig, build_dataset
from datasets.labelling import label_session

RESULTS = Path(__file__).parent / "results"
RIG = Path(sys.executable).with_name("rig")


def sessions(total: int) -> dict[str, list[Path]]:
    """Record (once) and label the sessions: per split, one slip and one pick session."""
    base = RESULTS / f"dataset-sessions-{total}"
    sizes = {"train": total * 5 // 7, "val": total // 7, "test": total - total * 6 // 7}
    out: dict[str, list[Path]] = {}
    for seed, (split, n) in enumerate(sizes.items(), start=101):
        for protocol, count in (("slip", n // 2), ("pick", n - n // 2)):
            parent = base / f"{split}-{protocol}"
            found = sorted(parent.glob("*/session.json"))
            if not found:
                shutil.rmtree(parent, ignore_errors=True)
                cmd = [str(RIG), "run", "--protocol", protocol, "--n", str(count)]
                cmd += ["--seed", str(seed), "--out", str(parent)]
                print("recording:", " ".join(cmd[1:]), flush=True)
                subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
                found = sorted(parent.glob("*/session.json"))
            path = found[0].parent
            label_session(path)
            out.setdefault(split, []).append(path)
    return out


def _read(path: Path) -> int:
    return sum(1 for _ in open_trial(path).messages())


def read_all(files: list[Path], workers: int) -> float:
    start = time.perf_counter()
    if workers == 1:
        for f in files:
            _read(f)
    else:
        with ProcessPoolExecutor(workers) as pool:
            list(pool.map(_read, files, chunksize=8))
    return time.perf_counter() - start


def build(by_session: dict[str, list[Path]], out: Path, workers: int) -> float:
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    build_dataset(out, by_session=by_session, config=BuildConfig(workers=workers))
    return time.perf_counter() - start


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=350)
    p.add_argument("--repeat", type=int, default=2)
    args = p.parse_args()
    by_session = sessions(args.trials)
    files = sorted(
        f for paths in by_session.values() for s in paths for f in s.glob("trial-*.mcap")
    )
    n = len(files)
    out = RESULTS / "dataset-bench-out"
    runs: dict[str, list[float]] = {"read_1": [], "read_2": [], "build_2": []}
    for _ in range(args.repeat):  # interleaved, so a busy machine slows each alike
        runs["read_1"].append(read_all(files, 1))
        runs["read_2"].append(read_all(files, 2))
        runs["build_2"].append(build(by_session, out, 2))
    best = {k: min(v) for k, v in runs.items()}
    manifest = json.loads((out / "manifest.json").read_text())
    rows = sum(s["samples"] for s in manifest["splits"].values())
    result = {
        "trials": n,
        "rows": rows,
        "cores": os.cpu_count(),
        "load_average_at_end": os.getloadavg(),
        "seconds": runs,
        "trials_per_s": {k: n / v for k, v in best.items()},
        "build_over_read_1": best["build_2"] / best["read_1"],
        "build_over_read_2": best["build_2"] / best["read_2"],
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "dataset.json").write_text(json.dumps(result, indent=2) + "\n")
    print(f"{n} trials, {rows} rows, {os.cpu_count()} cores, best of {args.repeat}")
    for k, label in (("read_1", "read, 1 process"), ("read_2", "read, 2 processes"),
                     ("build_2", "build, 2 workers")):  # fmt: skip
        print(f"  {label:<18} {best[k]:7.2f} s  {n / best[k]:6.1f} trials/s")
    print(f"  build / read(1 process)  = {result['build_over_read_1']:.2f}")
    print(f"  build / read(2 processes) = {result['build_over_read_2']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
