"""The simulated calibration study behind docs/simulation.md, through the `rig` command.

It records lab and plant sessions on the realistic simulated world with seeds of its
own, labels them (`rig label`), builds one dataset split by session (`rig dataset
build --train … --val … --test … --plant …`), runs `rig analyze ablation` (the paper's
single-sensor table, on the validation split and then the test split) and `rig analyze
combos` (the twelve combinations' events, test and plant), scores the labeller on
further sessions (`rig label --score`), and writes docs/simulation.md with every figure
beside the paper's.

- lab: `--train-sessions` × `--trials` trials of the `mixed-grips` protocol on the
  built-in simulated rig (each session holds fixed-point and magnet trials, drawn from
  its seed and recorded in its schedule; the simulated operator releases in the magnet
  trials; a fifth of the trials close at the plant set's light grip, so that the lab set
  has seen the gripper the plant set fails its fruit with), one validation session and
  one test session of `--test-trials` trials, of which the dataset takes the first
  `--test-per-outcome` failed grasps and as many successful picks (the paper's test set:
  25 and 25; `rig dataset build --per-outcome test=25`);
- plant: `--plant-trials` trials of the `plant-mixed` protocol on
  `rig/rigs/sim-plant.toml` (fruit on its plant; two thirds of the trials at a light
  grip, so that failed grasps and picks both come), of which the dataset takes the first
  `--plant-per-outcome` of each (the paper's 15 and 15) as it takes the test set's;
- labeller: one more `mixed-grips` session per `--label-seeds` seed, scored against
  `/sim/truth`.
- fits: every model once per `--fit-seeds` seed (`rig analyze --seed`); with more than
  one, a cell is the fits' mean beside their range and an event count is given fit by
  fit, because one fit is one draw (in the study of 2026-12-25 the seed alone moved a
  forest's cell on validation by at most 3 points, but an event count by up to 96 and
  an LSTM's cell by up to 75).

Each step skips what is already there, so a run that stopped goes on where it was:

    .venv/bin/python bench/sim_study.py --out study/          # about an hour on 2 cores
    .venv/bin/python bench/sim_study.py --out study/ --report-only

The page goes to `STUDY/simulation.md`, the study's own; `--doc docs/simulation.md` makes
the repository's page from it (its hand-written second half is kept), so a study with
seeds of your own never writes over the committed one unless asked to.
"""

import argparse
import json
import os
import subprocess
import sys
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from analysis.events import EVENT_LABELS, EVENTS
from analysis.figures import NAMES
from analysis.paper import CLASSES, PAPER_EVENTS, WITHIN_POINTS, paper_f1
from analysis.sensors import SENSORS
from analysis.tables import ABLATION_LABELS

ROOT = Path(__file__).resolve().parents[1]
# the `rig` command of this environment, as the README runs it
RIG = [str(Path(sys.executable).with_name("rig"))]
PLANT = ROOT / "rig" / "rigs" / "sim-plant.toml"
# the lab sessions' protocol: `mixed` with a fifth of its trials at the plant set's light grip
LAB_PROTOCOL = "mixed-grips"


def run(cmd: list, log: Path) -> None:
    """Run one `rig` command (niced), its output appended to `log`; fail loudly."""
    with open(log, "a") as f:
        f.write(f"$ {' '.join(str(c) for c in cmd)}\n")
        f.flush()
        done = subprocess.run(
            ["nice", "-n", "5", *map(str, cmd)], cwd=ROOT, stdout=f, stderr=subprocess.STDOUT
        )
    if done.returncode != 0:
        raise SystemExit(f"failed ({done.returncode}): {' '.join(map(str, cmd))}; see {log}")


def sessions_in(folder: Path) -> list[Path]:
    return sorted(p for p in folder.glob("*") if (p / "session.json").exists())


def record(out: Path, args, log: Path) -> dict[str, list[Path]]:
    plan = []
    for i in range(args.train_sessions):
        plan.append(("train", None, LAB_PROTOCOL, args.trials, args.seed + 1 + i))
    plan.append(("val", None, LAB_PROTOCOL, args.trials, args.seed + 100))
    plan.append(("test", None, LAB_PROTOCOL, args.test_trials, args.seed + 200))
    plan.append(("plant", PLANT, "plant-mixed", args.plant_trials, args.seed + 300))
    for seed in args.label_seeds:
        plan.append(("labeller", None, LAB_PROTOCOL, args.label_trials, seed))

    def one(item):
        split, rig, protocol, n, seed = item
        folder = out / "sessions" / split / f"seed-{seed}"
        if sessions_in(folder):
            return
        cmd = [*RIG, "run", *(["--rig", rig] if rig else []), "--protocol", protocol]
        cmd += ["--n", n, "--seed", seed]
        run([*cmd, "--headless", "--out", folder], log)

    with ThreadPoolExecutor(args.parallel) as pool:
        list(pool.map(one, plan))
    splits: dict[str, list[Path]] = {}
    for split in ("train", "val", "test", "plant", "labeller"):
        splits[split] = [
            s for f in sorted((out / "sessions" / split).glob("seed-*")) for s in sessions_in(f)
        ]
    return splits


def label(splits, log: Path) -> None:
    for sessions in splits.values():
        for s in sessions:
            if not (s / "labels").exists():
                run([*RIG, "label", s], log)


def score_labeller(splits, out: Path) -> dict:
    sys.path.insert(0, str(ROOT))
    from datasets.labelling import label_session
    from datasets.score import SessionScore

    def summary(scores) -> dict:
        total = SessionScore(scores)
        return {
            "trials": len(scores),
            "agreement": total.agreement,
            "separation_median_s": total.median_error_s("separation_error_s"),
            "failure_median_s": total.median_error_s("failure_error_s"),
            "slips_required": total.slips_required,
            "slips_found": total.slips_found,
            "outcomes_wrong": total.outcome_mismatches,
        }

    per_session = {s: [r.score for r in label_session(s, score=True)] for s in splits["labeller"]}
    result = {
        "sessions": [str(s) for s in per_session],
        **summary([x for scores in per_session.values() for x in scores]),
        # each session on its own, by the seed its folder is named after (seed-N)
        "by_seed": {
            s.parent.name.removeprefix("seed-"): summary(scores)
            for s, scores in per_session.items()
        },
    }
    (out / "labeller.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def build(splits, out: Path, args, log: Path) -> Path:
    data = out / "data"
    if not (data / "manifest.json").exists():
        cmd = [*RIG, "dataset", "build", "--out", data]
        for split in ("train", "val", "test", "plant"):
            cmd += [f"--{split}", *splits[split]]
        # balanced as the paper's sets were: its test set 25 failed grasps and 25 picks,
        # its plant set 15 and 15, out of what was recorded
        for split, n in (("test", args.test_per_outcome), ("plant", args.plant_per_outcome)):
            if n:
                cmd += ["--per-outcome", f"{split}={n}"]
        run(cmd, log)
    return data


def _suffix(seed: int) -> str:
    """Fit seed 0 keeps the folder names of a study of one fit; the others add theirs."""
    return "" if seed == 0 else f"-seed{seed}"


def analyze(data: Path, out: Path, args, log: Path) -> None:
    """The forest first (val and test ablation, the combinations), then the LSTM; each
    once per `--fit-seeds` seed, the models' seed (`rig analyze --seed`)."""
    steps = [("ablation-val", "ablation", "val", "rf"), ("ablation-test", "ablation", "test", "rf")]
    if not args.skip_combos:
        steps.append(("combos", "combos", None, "both" if args.lstm_combos else "rf"))
    if args.lstm:
        steps.append(("ablation-val-lstm", "ablation", "val", "lstm"))
        if args.lstm_test:
            steps.append(("ablation-test-lstm", "ablation", "test", "lstm"))
    for seed in args.fit_seeds:
        for folder_name, action, split, model in steps:
            folder = out / (folder_name + _suffix(seed))
            if (folder / "results.json").exists():
                continue
            cmd = [*RIG, "analyze", action, "--dataset", data, "--model", model]
            if split is not None:
                cmd += ["--split", split]
            if model != "rf" and args.lstm_subsample > 1:
                cmd += ["--lstm-subsample", args.lstm_subsample]
            run([*cmd, "--seed", seed, "--out", folder, "--overwrite"], log)


def _merged(out: Path, split: str, seeds) -> list[dict]:
    """The forest's ablation of `split` with the LSTM's results added where run, one per
    fit seed whose forest has run."""
    merged = []
    for seed in seeds:
        path = out / f"ablation-{split}{_suffix(seed)}" / "results.json"
        if not path.exists():
            continue
        result = json.loads(path.read_text())
        lstm = out / f"ablation-{split}-lstm{_suffix(seed)}" / "results.json"
        if lstm.exists():
            other = json.loads(lstm.read_text())
            result["models"] = [*result["models"], "lstm"]
            result["lstm_configs"] = other.get("configs")
            for sensor, models in other["results"].items():
                result["results"].setdefault(sensor, {}).update(models)
        merged.append(result)
    return merged


def _combos(out: Path, seeds) -> list[dict]:
    paths = [out / f"combos{_suffix(seed)}" / "results.json" for seed in seeds]
    return [json.loads(p.read_text()) for p in paths if p.exists()]


# --- the report ----------------------------------------------------------------------


def _f1(result: dict, sensor: str, kind: str, cls: str) -> float | None:
    r = result["results"].get(sensor, {}).get(kind)
    return None if r is None else 100 * r["per_class"][cls]["f1"]


def _f1s(results: list[dict], sensor: str, kind: str, cls: str) -> list[float]:
    """The cell's F1 in each fit that has it."""
    return [v for r in results if (v := _f1(r, sensor, kind, cls)) is not None]


def _mean(values) -> float:
    return sum(values) / len(values)


def ablation_section(results: list[dict], split: str) -> tuple[str, dict]:
    """The ablation's tables: one fit's F1, or the mean of several with their range."""
    kinds = [k for k in ("rf", "lstm") if any(k in r["models"] for r in results)]
    several = any(len([r for r in results if k in r["models"]]) > 1 for k in kinds)
    lines = [
        f"F1 per class on the **{split}** split (%), simulator beside the paper's validation "
        "figure: `sim (paper)`"
        + (", where `sim` is the mean of the fits and `[low–high]` their range" if several else "")
        + "; bold where the simulator is within ±10 points.",
        "",
    ]
    tally = {}
    for kind in kinds:
        fits = [r for r in results if kind in r["models"]]
        within = total = 0
        within_by_fit = [0] * len(fits)
        lines.append(f"**{'Random forest' if kind == 'rf' else 'LSTM'}**")
        lines.append("")
        for group in (SENSORS[:4], SENSORS[4:]):
            head = [ABLATION_LABELS[s] for s in group]
            lines.append("| | " + " | ".join(head) + " |")
            lines.append("|---" * (len(group) + 1) + "|")
            for c in CLASSES:
                row = [NAMES[c]]
                for s in group:
                    paper = paper_f1(s, kind, c)
                    per_fit = [_f1(r, s, kind, c) for r in fits]
                    values = [v for v in per_fit if v is not None]
                    if not values:
                        row.append(f"– ({paper})")
                        continue
                    sim = _mean(values)
                    ok = abs(sim - paper) <= WITHIN_POINTS
                    within += ok
                    total += 1
                    for i, v in enumerate(per_fit):
                        within_by_fit[i] += v is not None and abs(v - paper) <= WITHIN_POINTS
                    spread = f" [{min(values):.0f}–{max(values):.0f}]" if len(values) > 1 else ""
                    cell = f"{sim:.0f}{spread} ({paper})"
                    row.append(f"**{cell}**" if ok else cell)
                lines.append("| " + " | ".join(row) + " |")
            lines.append("")
        summary = f"{within} of {total} cells within ±{WITHIN_POINTS} points of the paper's"
        if len(fits) > 1:
            summary += f" by the mean of {len(fits)} fits; by fit " + ", ".join(
                str(n) for n in within_by_fit
            )
        lines.append(summary + ".")
        lines.append("")
        tally[kind] = (within, total)
    return "\n".join(lines), tally


def findings(ablation: list[dict], combos: list[dict]) -> list[str]:
    """The paper's findings, checked on the simulator (RF; the mean over fits)."""
    out = []

    def f(s, c):
        return _mean(_f1s(ablation, s, "rf", c))

    easiest = []
    for s in SENSORS:
        if s == "tactile":
            continue
        scores = {c: f(s, c) for c in CLASSES}
        easiest.append(max(scores, key=scores.get) == "failed_grasp")
    out.append(
        f"- failed grasp the easiest class for every sensor but tactile: "
        f"{'holds' if all(easiest) else 'does not hold'} "
        f"({sum(easiest)} of {len(easiest)} sensors)"
    )
    four = ("imu", "ir", "tension", "tactile")
    for c, name in (("slip", "slip"), ("successful_pick", "successful pick")):
        weakest = min(four, key=lambda s: f(s, c))
        out.append(
            f"- IMU alone the weakest of IMU/IR/tension/tactile on {name}: "
            f"{'holds' if weakest == 'imu' else f'does not hold (weakest: {weakest})'} "
            f"({', '.join(f'{s} {f(s, c):.0f}' for s in four)})"
        )
    best = max(four, key=lambda s: f(s, "successful_pick"))
    out.append(
        f"- tension the best of those four on successful pick: "
        f"{'holds' if best == 'tension' else f'does not hold (best: {best})'}"
    )
    with_plant = [r for r in combos if "plant" in r["splits"]]
    if with_plant:

        def usp(k) -> list[int]:
            return [
                r["results"][k]["rf"]["splits"]["plant"]["events"]["counts"][
                    "unsustained_successful_pick"
                ]
                for r in with_plant
            ]

        pairs = [
            ("imu+ir", "imu+ir+tension"),
            ("imu+ir+tactile", "imu+ir+tension+tactile"),
            ("imu+tactile", "imu+tension+tactile"),
            ("imu+camera_com", "imu+tension+camera_com"),
        ]
        cut = [sum(usp(b)) <= sum(usp(a)) for a, b in pairs]
        fewer = any(sum(usp(b)) < sum(usp(a)) for a, b in pairs)
        detail = ", ".join(f"{a} {_counts(usp(a))} → +tension {_counts(usp(b))}" for a, b in pairs)
        out.append(
            f"- adding tension cuts unsustained successful picks on plant data"
            f"{' (summed over the fits)' if len(with_plant) > 1 else ''}: "
            f"{'holds' if all(cut) and fewer else 'does not hold'} ({detail})"
        )
    return out


def _counts(values: list[int]) -> str:
    """One fit's count, or each fit's, in seed order."""
    return "/".join(str(v) for v in values)


def combos_section(results: list[dict]) -> str:
    first = results[0]
    has_plant = "plant" in first["splits"]
    several = len(results) > 1
    lines = [
        "Events per combination, RF (LSTM where run); each cell `sim | paper`"
        + (f", `sim` as each of the {len(results)} fits' count in seed order" if several else "")
        + f". Test: {_split_line(first, 'test')}; plant: "
        f"{_split_line(first, 'plant') if has_plant else 'none'}.",
        "",
        "| combination | event | test sim | test paper | plant sim | plant paper |",
        "|---|---|---|---|---|---|",
    ]
    for k in first["combinations"]:
        for e in EVENTS:
            el = EVENT_LABELS[e]
            paper = PAPER_EVENTS[k][e]
            cells = []
            for split in ("test", "plant"):
                vals = []
                for kind in ("rf", "lstm"):
                    counts = [
                        r["results"][k][kind]["splits"][split]["events"]["counts"][e]
                        for r in results
                        if kind in r["results"][k] and split in r["results"][k][kind]["splits"]
                    ]
                    if counts:
                        vals.append(_counts(counts))
                cells.append(
                    "–" if not vals else (vals[0] + (f" ({vals[1]})" if len(vals) > 1 else ""))
                )
            lines.append(
                f"| {first['labels'][k]} | {el} | {cells[0]} | {paper[0]} ({paper[1]}) | "
                f"{cells[1]} | {paper[2]} ({paper[3]}) |"
            )
    return "\n".join(lines)


def _split_line(result: dict, split: str) -> str:
    info = result["dataset"]["splits"].get(split, {})
    outcomes = ", ".join(f"{v} {k}" for k, v in sorted(info.get("outcomes", {}).items()))
    return f"{info.get('trials', 0)} trials ({outcomes})"


def _protocol_of(lab: dict) -> str:
    """The protocol the labeller's sessions were recorded with (their session.json), so
    that a study recorded before LAB_PROTOCOL changed is described as it was made;
    LAB_PROTOCOL where they are not where the study left them."""
    files = [Path(s) / "session.json" for s in lab["sessions"]]
    names = {json.loads(f.read_text())["protocol"] for f in files if f.exists()}
    return names.pop() if len(names) == 1 else LAB_PROTOCOL


def labeller_section(lab: dict, trials: int) -> list[str]:
    """The labeller's scores against `/sim/truth`, per session and pooled, with targets."""

    def ms(v) -> str:
        return "–" if v is None else f"{1000 * v:.1f} ms"

    def row(name: str, r: dict, bold: bool = False) -> str:
        b = "**" if bold else ""
        cells = (
            f"{100 * r['agreement']:.2f} %",
            f"{r['slips_found']} of {r['slips_required']}",
            f"{ms(r['separation_median_s'])} / {ms(r['failure_median_s'])}",
            str(r["outcomes_wrong"]),
        )
        return f"| {b}{name}{b} | " + " | ".join(f"{b}{c}{b}" for c in cells) + " |"

    times_ok = all(
        v is None or v <= 0.02 for v in (lab["separation_median_s"], lab["failure_median_s"])
    )
    slips_ok = lab["slips_found"] >= 0.95 * lab["slips_required"]
    agree_ok = lab["agreement"] >= 0.98
    lines = [
        "## The automatic labeller on the realistic world",
        "",
        f"`rig label --score` on {lab['trials']} trials of sessions never tuned on, measured "
        f"on the simulator (`rig run --protocol {_protocol_of(lab)} --n {trials} --seed S "
        "--headless`, then `rig label SESSION --score`):",
        "",
        "| seed | agreement with `/sim/truth` | slips > 100 ms found | separation / failure "
        "error, median | outcomes wrong |",
        "|---|---|---|---|---|",
    ]
    lines += [row(seed, r) for seed, r in lab.get("by_seed", {}).items()]
    lines += [
        row(f"all {lab['trials']} trials", lab, bold=True),
        "",
        f"Pooled, against the targets: agreement ≥ 98 % "
        f"{'reached' if agree_ok else 'not reached'}; slips found ≥ 95 % "
        f"{'reached' if slips_ok else 'not reached'}; separation and failure times "
        f"≤ 20 ms (median) {'reached' if times_ok else 'not reached'}.",
    ]
    return lines


def _selection_line(data: Path) -> str:
    """What `--per-outcome` took, from the dataset's manifest ('' where nothing was)."""
    manifest = data / "manifest.json"
    if not manifest.exists():
        return ""
    m = json.loads(manifest.read_text())
    quotas = m["config"]["split"].get("per_outcome", {})
    if not quotas:
        return ""
    left = Counter(e["split"] for e in m.get("unselected", []))
    taken = "; ".join(
        f"{split}: the first {n} failed grasps and {n} successful picks of "
        f"{m['splits'][split]['trials'] + left[split]} recorded trials"
        for split, n in quotas.items()
    )
    return f" (`rig dataset build --per-outcome`, as the paper's sets were balanced: {taken})"


def report(out: Path, doc: Path, args, labeller: dict | None) -> None:
    val = _merged(out, "val", args.fit_seeds)
    test = _merged(out, "test", args.fit_seeds)
    combos = _combos(out, args.fit_seeds)
    if not val:
        raise SystemExit(f"no forest ablation of the validation split in {out}: run the study")
    if not (out / "study.json").exists():
        raise SystemExit(
            f"no study.json in {out}: the study has not finished; run it again without "
            "--report-only and it goes on where it stopped"
        )
    meta = json.loads((out / "study.json").read_text())
    val_text, val_tally = ablation_section(val, "val")
    kept = doc.read_text() if doc.exists() else ""
    where = "this page" if MARKER in kept else "`docs/simulation.md` in the repository"
    parts = [
        "# The simulated world, calibrated against the paper",
        "",
        "Generated by `bench/sim_study.py` (do not edit by hand); what the world models, and "
        f"the source of each magnitude, is in the second half of {where}.",
        "",
        "## The study",
        "",
        f"- command: `{meta['command']}`, at commit `{meta['commit']}`, {meta['date']}, "
        f"{meta['seconds'] / 60:.0f} min on {os.cpu_count()} cores",
        f"- seeds: lab train {meta['seeds']['train']}, val {meta['seeds']['val']}, test "
        f"{meta['seeds']['test']}, plant {meta['seeds']['plant']}, labeller "
        f"{meta['seeds']['labeller']}; the world was tuned on seeds 500–502 and other "
        "small sessions, and single magnitudes were tried on the training and validation "
        "sessions (each try is written up in the second half of this page); the test, "
        "plant and labeller seeds were never used to tune",
        f"- dataset `{out / 'data'}`: {_split_line(val[0], 'train')} train, "
        f"{_split_line(val[0], 'val')} val, {_split_line(val[0], 'test')} test, "
        f"{_split_line(val[0], 'plant')} plant; split by session" + _selection_line(out / "data"),
        "- the pipeline: `rig label` → `rig dataset build --train … --val … --test … --plant …` "
        "→ `rig analyze ablation --split val|test` → `rig analyze combos`",
        f"- fits: every model with `rig analyze … --seed S` for S in "
        f"{', '.join(map(str, args.fit_seeds))} (the forests' bootstrap draws and feature "
        "choices, the LSTM's initial weights and batches)",
        "",
    ]
    notes = out / "notes.md"
    if notes.exists():
        parts += ["### Notes on this run", "", notes.read_text().strip(), ""]
    parts += [
        "## Single-sensor ablation (the paper's table 3)",
        "",
        val_text,
    ]
    for kind, (w, t) in val_tally.items():
        parts.append(
            f"Target for the RF: at least 24 of 32 cells within ±10 points — "
            f"**{'reached' if w >= 24 else 'not reached'}** ({kind}: {w} of {t})."
            if kind == "rf"
            else ""
        )
    parts += ["", "### The paper's findings, on the simulator (RF, validation)", ""]
    parts += findings(val, combos)
    if test:
        test_text, _ = ablation_section(test, "test")
        parts += [
            "",
            "### The same ablation on the test split (reported after tuning)",
            "",
            test_text,
        ]
    if combos:
        parts += [
            "",
            "## The twelve combinations (the paper's results table)",
            "",
            combos_section(combos),
        ]
    if labeller is not None:
        parts += ["", *labeller_section(labeller, args.label_trials)]
    model = kept[kept.index(MARKER) :] if MARKER in kept else MARKER + "\n"
    doc.write_text("\n".join(parts) + "\n\n" + model)


# docs/simulation.md below this line is written by hand (the world's model and sources)
MARKER = "<!-- below: the world's model, written by hand; bench/sim_study.py keeps it -->"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True, help="study folder (resumable)")
    p.add_argument(
        "--doc",
        type=Path,
        help="the page to write (default: OUT/simulation.md; docs/simulation.md for the "
        "repository's, whose hand-written half is kept)",
    )
    p.add_argument("--seed", type=int, default=7000, help="base of the study's seeds")
    p.add_argument("--train-sessions", type=int, default=5)
    p.add_argument("--trials", type=int, default=50, help="trials per lab session")
    # enough that the quotas below are met (about half of the lab trials and two fifths of
    # the plant trials end in a pick); a shortfall stops the build, saying so
    p.add_argument("--test-trials", type=int, default=70, help="trials of the test session")
    p.add_argument(
        "--test-per-outcome",
        type=int,
        default=25,
        help="failed grasps and picks the test split takes (0: every trial; default 25)",
    )
    p.add_argument("--plant-trials", type=int, default=60)
    p.add_argument(
        "--plant-per-outcome",
        type=int,
        default=15,
        help="failed grasps and picks the plant split takes (0: every trial; default 15)",
    )
    # never tuned on (the labeller was tuned on 9201 and 9202)
    p.add_argument("--label-seeds", type=int, nargs="*", default=[9100, 9500, 9501])
    p.add_argument("--label-trials", type=int, default=20)
    p.add_argument("--parallel", type=int, default=2, help="sessions recorded at once")
    p.add_argument("--no-lstm", dest="lstm", action="store_false", help="ablation RF only")
    p.add_argument("--lstm-combos", action="store_true", help="combos with the LSTM too")
    p.add_argument("--lstm-test", action="store_true", help="test-split ablation with the LSTM")
    p.add_argument(
        "--lstm-subsample", type=int, default=1, help="rig analyze --lstm-subsample (default 1)"
    )
    p.add_argument("--skip-combos", action="store_true")
    p.add_argument(
        "--fit-seeds",
        type=int,
        nargs="+",
        default=[0],
        metavar="S",
        help="fit every model once per seed and report the mean and range (default 0)",
    )
    p.add_argument("--report-only", action="store_true")
    args = p.parse_args(argv)
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    doc = args.doc if args.doc is not None else out / "simulation.md"
    log = out / "study.log"
    start = time.perf_counter()
    splits = record(out, args, log) if not args.report_only else None
    if splits is None:
        splits = {
            s: [x for f in sorted((out / "sessions" / s).glob("seed-*")) for x in sessions_in(f)]
            for s in ("train", "val", "test", "plant", "labeller")
        }
    labeller = None
    if not args.report_only:
        label(splits, log)
        labeller = score_labeller(splits, out)
        data = build(splits, out, args, log)
        analyze(data, out, args, log)
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
        ).stdout.strip()
        meta = {
            "command": "python bench/sim_study.py " + " ".join(argv or sys.argv[1:]),
            "commit": commit,
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "seconds": time.perf_counter() - start,
            "seeds": {
                "train": [args.seed + 1 + i for i in range(args.train_sessions)],
                "val": args.seed + 100,
                "test": args.seed + 200,
                "plant": args.seed + 300,
                "labeller": list(args.label_seeds),
            },
        }
        (out / "study.json").write_text(json.dumps(meta, indent=2) + "\n")
    elif (out / "labeller.json").exists():
        labeller = json.loads((out / "labeller.json").read_text())
    report(out, doc, args, labeller)
    print(f"wrote {doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
