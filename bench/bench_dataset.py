"""Dataset build speed against just reading the same trial files' messages.

Records the simulated sessions once (the paper's 250 / 50 / 50 trials: half `slip`,
half `pick` in each set, 350 in all) under bench/results/dataset-sessions/, labels them,
then times, in the same run and on the same cores:

- read, 1 process: `TrialFile.messages()` over every topic of every file, decoded;
- read, 2 processes: the same, the files shared between two processes;
- build, 2 workers: `rig dataset build --train … --val … --test …` as a library call;
- build, 1 worker: the same in this process, so its CPU time can be read beside the
  1-process read's (CPU seconds do not depend on what else the machine is running).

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


def read_all(files: list[Path], workers: int) -> tuple[float, float]:
    """(wall, this process's CPU) seconds to read every message of every file."""
    start, cpu = time.perf_counter(), time.process_time()
    if workers == 1:
        for f in files:
            _read(f)
    else:
        with ProcessPoolExecutor(workers) as pool:
            list(pool.map(_read, files, chunksize=8))
    return time.perf_counter() - start, time.process_time() - cpu


def build(by_session: dict[str, list[Path]], out: Path, workers: int) -> tuple[float, float]:
    shutil.rmtree(out, ignore_errors=True)
    start, cpu = time.perf_counter(), time.process_time()
    build_dataset(out, by_session=by_session, config=BuildConfig(workers=workers))
    return time.perf_counter() - start, time.process_time() - cpu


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
    runs: dict[str, list[float]] = {k: [] for k in ("read_1", "read_2", "build_2", "build_1")}
    cpu: dict[str, list[float]] = {"read_1": [], "build_1": []}
    loads = []
    for _ in range(args.repeat):  # interleaved, so a busy machine slows each alike
        for key, run in (
            ("read_1", lambda: read_all(files, 1)),
            ("read_2", lambda: read_all(files, 2)),
            ("build_2", lambda: build(by_session, out, 2)),
            ("build_1", lambda: build(by_session, out, 1)),
        ):
            wall, used = run()
            runs[key].append(wall)
            if key in cpu:
                cpu[key].append(used)
        loads.append(os.getloadavg()[0])
    best = {k: min(v) for k, v in runs.items()}
    manifest = json.loads((out / "manifest.json").read_text())
    rows = sum(s["samples"] for s in manifest["splits"].values())
    per_round = [b / r for b, r in zip(runs["build_2"], runs["read_1"], strict=True)]
    result = {
        "trials": n,
        "rows": rows,
        "cores": os.cpu_count(),
        "load_average_1min_after_each_round": loads,
        "wall_s": runs,
        "cpu_s": cpu,
        "trials_per_s_best": {k: n / v for k, v in best.items()},
        "build_2_over_read_1_best": best["build_2"] / best["read_1"],
        "build_2_over_read_2_best": best["build_2"] / best["read_2"],
        "build_2_over_read_1_per_round": per_round,
        "build_cpu_over_read_cpu": min(cpu["build_1"]) / min(cpu["read_1"]),
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "dataset.json").write_text(json.dumps(result, indent=2) + "\n")
    print(f"{n} trials, {rows} rows, {os.cpu_count()} cores, best of {args.repeat}")
    labels = {
        "read_1": "read, 1 process",
        "read_2": "read, 2 processes",
        "build_2": "build, 2 workers",
        "build_1": "build, 1 worker",
    }
    for key, label in labels.items():
        print(f"  {label:<18} {best[key]:7.2f} s  {n / best[key]:6.1f} trials/s")
    print(f"  build(2) / read(1 process)   = {result['build_2_over_read_1_best']:.2f} (best)")
    print(f"  build(2) / read(2 processes) = {result['build_2_over_read_2_best']:.2f} (best)")
    rounds = ", ".join(f"{r:.2f}" for r in per_round)
    print(f"  build(2) / read(1), per round = {rounds}")
    print(f"  build CPU / read CPU (1 process each) = {result['build_cpu_over_read_cpu']:.2f}")
    print(f"  load average after each round: {', '.join(f'{v:.1f}' for v in loads)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
