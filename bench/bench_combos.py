"""`rig analyze combos` with two commits on one dataset: wall time, CPU time, same numbers.

    .venv/bin/python bench/bench_combos.py --dataset /tmp/an250/ds --before c7da3b1
    .venv/bin/python bench/bench_combos.py --dataset D --before c7da3b1 --model rf --rounds 2
    .venv/bin/python bench/bench_combos.py --dataset D --before . --scheduler tcp://…:8786

Each side runs `rig analyze combos --dataset D --jobs J` (plus the options given) from
its own checkout (a temporary `git worktree` for a commit, this tree for `.`), with this
virtual environment's packages, in a child process; the sides alternate, `--before`
first, for `--rounds` rounds. `--scheduler` runs the *after* side on that Dask cluster
(the before side stays local joblib): the same code, local against cluster.

- *wall s*: the child process from start to exit (loading the dataset, the sweep, the
  report and its figures); *sweep s*: the report's own `timing.seconds`;
- *CPU s*: user + system time of the child and everything it started (joblib workers);
- *same numbers*: every number of both `results.json` files but the timings (fit
  seconds, per-epoch seconds, the sweep's time, where it ran) is equal.

Exit 0 when every round's reports agree, 1 otherwise. Figures go to
`bench/results/combos.json`.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import machine  # bench/machine.py, beside this script

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "bench" / "results"
_RUN = "import sys; from rig_suite.cli import main; sys.exit(main(sys.argv[1:]))"
TIMING_KEYS = {"fit_seconds", "seconds", "timing", "scheduler"}


def _checkout(rev: str, parent: Path) -> Path:
    if rev == ".":
        return REPO
    path = parent / f"tree-{rev.replace('/', '_')}"
    subprocess.run(
        ["git", "-C", str(REPO), "worktree", "add", "--detach", "-q", str(path), rev], check=True
    )
    return path


def _combos(tree: Path, out: Path, args: list[str]) -> dict:
    """Run the combos command of `tree`; its wall and CPU seconds and results.json."""
    env = {**os.environ, "PYTHONPATH": str(tree), "CI": "1", "COLUMNS": "120"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", _RUN, "analyze", "combos", *args, "--out", str(out)],
        env=env,
        capture_output=True,
        text=True,
        cwd=tree,
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        sys.exit(f"combos with {tree} failed:\n{done.stdout}\n{done.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    result = json.loads((out / "results.json").read_text())
    return {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2), "result": result}


def _numbers(obj):
    """`obj` without its timings: what must be the same for the same seed."""
    if isinstance(obj, dict):
        return {k: _numbers(v) for k, v in obj.items() if k not in TIMING_KEYS}
    if isinstance(obj, list):
        return [_numbers(v) for v in obj]
    return obj


def _differences(a, b, path="") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}/{k}: only in one" for k in a.keys() ^ b.keys()]
        for k in a.keys() & b.keys():
            out += _differences(a[k], b[k], f"{path}/{k}")
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True)) for d in _differences(x, y)]
    return [] if a == b else [f"{path}: {str(a)[:60]} != {str(b)[:60]}"]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", type=Path, default=Path("/tmp/an250/ds"))
    p.add_argument("--before", default="c7da3b1", help="commit to compare with (. this tree)")
    p.add_argument("--after", default=".", help="commit measured (default: this tree)")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--rounds", type=int, default=1)
    p.add_argument("--scheduler", help="run the after side on this Dask scheduler")
    p.add_argument("--out", type=Path, default=RESULTS / "combos.json")
    args, extra = p.parse_known_args()  # the rest goes to `rig analyze combos`
    command = ["--dataset", str(args.dataset), "--jobs", str(args.jobs), "--trials", "1", *extra]
    rows, same = [], True
    with tempfile.TemporaryDirectory(prefix="bench-combos-") as tmp:
        tmp = Path(tmp)
        trees = {"before": _checkout(args.before, tmp), "after": _checkout(args.after, tmp)}
        try:
            for r in range(args.rounds):
                runs = {}
                for side in ("before", "after"):
                    cluster = side == "after" and args.scheduler
                    opts = command + (["--scheduler", args.scheduler] if cluster else [])
                    load = os.getloadavg()[0]
                    runs[side] = _combos(trees[side], tmp / f"{side}-{r}", opts)
                    runs[side]["load_before"] = round(load, 2)
                    runs[side]["load_after"] = round(os.getloadavg()[0], 2)
                    t = runs[side]
                    print(
                        f"round {r + 1} {side:>6}: wall {t['wall_s']:8.1f} s  sweep "
                        f"{t['result']['timing']['seconds']:8.1f} s  CPU {t['cpu_s']:8.1f} s  "
                        f"load {t['load_before']:.1f}→{t['load_after']:.1f}",
                        flush=True,
                    )
                diff = _differences(
                    _numbers(runs["before"]["result"]), _numbers(runs["after"]["result"])
                )
                same &= not diff
                print(f"round {r + 1}: {'same numbers' if not diff else 'DIFFERENT: ' + diff[0]}")
                rows.append(
                    {
                        "round": r + 1,
                        "same_numbers": not diff,
                        "differences": diff[:20],
                        **{
                            side: {
                                "wall_s": t["wall_s"],
                                "sweep_s": t["result"]["timing"]["seconds"],
                                "cpu_s": t["cpu_s"],
                                "load_before": t["load_before"],
                                "load_after": t["load_after"],
                            }
                            for side, t in runs.items()
                        },
                        "wall_ratio_before_over_after": round(
                            runs["before"]["wall_s"] / runs["after"]["wall_s"], 3
                        ),
                    }
                )
        finally:
            for tree in trees.values():
                if tree != REPO:
                    subprocess.run(
                        ["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)],
                        check=False,
                    )
    result = {
        "dataset": str(args.dataset),
        "before": args.before,
        "after": args.after,
        "command": ["rig", "analyze", "combos", *command],
        "scheduler": args.scheduler,
        "machine": machine(),
        "rounds": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"written {args.out}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
