"""Random-forest fitting time against F1: the paper's settings, then window stride and max_samples.

On a dataset with the paper's 250-trial training split (build it once, see
docs/benchmarks.md), fits the forest on one sensor set with each (stride, max_samples)
setting, on `--jobs` cores, and scores it on the test and validation splits. Everything
else is the paper's: 100 trees, Gini, max features √n, 25-sample FFT windows.

- *fit s*: `analysis.fit` on the training split: normalise, windows and FFT, the forest;
- *F1*: per class on the test split; *cost*: the paper's settings' F1 minus this one's.

    .venv/bin/python bench/bench_forest.py --dataset /tmp/an250/ds [--jobs 2]
"""

import argparse
import json
import os
import time
from pathlib import Path

from analysis import ForestConfig, evaluate, fit, load_data
from machine import machine  # bench/machine.py, beside this script

RESULTS = Path(__file__).parent / "results"
GRID = "1:none,1:0.1,2:none,5:none,5:0.5,10:none,10:0.5,20:none"


def setting(text: str) -> tuple[int, float | None]:
    stride, samples = text.split(":")
    return int(stride), None if samples == "none" else float(samples)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", type=Path, default=Path("/tmp/an250/ds"))
    p.add_argument("--sensors", default="imu+tension+tactile+camera_com")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--grid", default=GRID, help="stride:max_samples,… (none: all rows)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=RESULTS / "forest.json")
    args = p.parse_args()
    data = load_data(args.dataset)
    train = data.split("train")
    print(f"{args.dataset}: {len(train.trial_ids)} training trials, {len(train)} rows", flush=True)
    rows = []
    for stride, samples in map(setting, args.grid.split(",")):
        load = os.getloadavg()[0]
        start = time.perf_counter()
        model = fit(
            data,
            args.sensors,
            "rf",
            ForestConfig(stride=stride, max_samples=samples, seed=args.seed),
            jobs=args.jobs,
            validate=False,
        )
        seconds = time.perf_counter() - start
        scores = {}
        for split in ("val", "test"):
            ev = evaluate(model, data, split, jobs=args.jobs)
            scores[split] = {
                "f1": {c: v["f1"] for c, v in ev.metrics["per_class"].items()},
                "macro_f1": ev.metrics["macro_f1"],
                "events": ev.events["counts"],
            }
        row = {
            "stride": stride,
            "max_samples": samples,
            "rows_fitted": model.meta["training"]["rows_fitted"],
            "fit_s": round(seconds, 2),
            "forest_s": model.meta["training"]["fit_seconds"],
            "load_before": round(load, 2),
            "load_after": round(os.getloadavg()[0], 2),
            **scores,
        }
        rows.append(row)
        f1 = " ".join(f"{v:.4f}" for v in row["test"]["f1"].values())
        print(
            f"stride {stride:>3} max_samples {str(samples):>5}  rows {row['rows_fitted']:>7}  "
            f"fit {seconds:7.1f} s  test F1 {f1}  load {load:.1f}",
            flush=True,
        )
    base = next((r for r in rows if r["stride"] == 1 and r["max_samples"] is None), rows[0])
    for r in rows:
        r["test_f1_cost"] = {c: base["test"]["f1"][c] - f for c, f in r["test"]["f1"].items()}
    result = {
        "dataset": str(args.dataset),
        "manifest_sha256": data.info["manifest_sha256"],
        "training_trials": len(train.trial_ids),
        "training_rows": len(train),
        "sensors": args.sensors,
        "jobs": args.jobs,
        "machine": machine(),
        "rows": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
