"""The `rig` command: the one place that wires every package together, lazily."""

import argparse
import sys
from pathlib import Path

from rich.console import Console

from rig.errors import RigError

EXIT_USAGE = 2


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    console = Console(highlight=False)
    if not hasattr(args, "handler"):
        parser.print_help()
        return EXIT_USAGE
    try:
        return args.handler(args, console) or 0
    except RigError as e:
        console.print(f"[bold red]error:[/] {e}", soft_wrap=True)
        return EXIT_USAGE


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rig", description="Run, record and inspect grasp trials.")
    sub = p.add_subparsers(title="commands", metavar="COMMAND")

    run = sub.add_parser(
        "run",
        help="run a protocol and record one MCAP file per trial",
        description="Run N trials of a protocol; each run makes a new session "
        "folder under --out and never overwrites anything. In a terminal it opens the "
        "operator console; --headless (or no terminal, or CI) shows a progress bar instead.",
    )
    run.add_argument("--protocol", help="slip or pick (see `rig protocols`)")
    run.add_argument("--n", type=int, help="number of trials")
    run.add_argument("--rig", type=Path, help="rig file (default: the built-in simulated rig)")
    run.add_argument(
        "--sim",
        action="store_true",
        help="simulate every device (with --rig: that rig's motion and limits)",
    )
    run.add_argument(
        "--wire-sim",
        action="store_true",
        help="run the real drivers against simulators on their real transports "
        "(fake xArm controller on 127.0.0.2, sensor board on a pty, camera from a file)",
    )
    run.add_argument("--seed", type=int, help="session seed (default: drawn and recorded)")
    run.add_argument(
        "--out",
        type=Path,
        default=Path("sessions"),
        help="folder that holds session folders (default: sessions/)",
    )
    run.add_argument(
        "--dry-run",
        action="store_true",
        help="print each trial's pull, duration and peaks; move and record nothing",
    )
    run.add_argument(
        "--realtime",
        action="store_true",
        help="pace the simulated rig to the wall clock (the console always does)",
    )
    run.add_argument(
        "--headless",
        action="store_true",
        help="no console: a progress bar, and the simulated operator on the simulated rig",
    )
    run.add_argument(
        "--resume",
        type=Path,
        metavar="SESSION",
        help="continue SESSION's schedule from its first trial not completed",
    )
    run.set_defaults(handler=_run)

    protocols = sub.add_parser("protocols", help="list the protocols")
    protocols.set_defaults(handler=_protocols)

    inspect = sub.add_parser("inspect", help="rates, gaps, drops and outcomes of a session")
    inspect.add_argument("session", type=Path)
    inspect.set_defaults(handler=_inspect)

    check = sub.add_parser(
        "check",
        help="preflight: connect to every device and report",
        description="Connect to every device of the rig file, print one row "
        "each, exit non-zero if any failed.",
    )
    check.add_argument("--rig", type=Path, help="rig file (default: the built-in simulated rig)")
    check.add_argument(
        "--wire-sim",
        action="store_true",
        help="run the real drivers against simulators on their real transports",
    )
    check.set_defaults(handler=_check)

    calibrate = sub.add_parser("calibrate", help="calibrate the sensor board's IMUs at rest")
    calibrate.add_argument("what", choices=["imu"], help="what to calibrate")
    calibrate.add_argument("--rig", type=Path, help="rig file with the real sensor board")
    calibrate.add_argument("--seconds", type=float, default=5.0, help="how long to average")
    calibrate.add_argument(
        "--write",
        action="store_true",
        help="store the biases in the rig file's [calibration.imu] section",
    )
    calibrate.add_argument(
        "--wire-sim", action="store_true", help="calibrate the simulated board on its pty instead"
    )
    calibrate.set_defaults(handler=_calibrate)

    sim = sub.add_parser(
        "sim",
        help="start a wire-level simulator for a real driver",
        description="board: the sensor board on a pty (prints the port); "
        "xarm: the fake xArm controller on 127.0.0.N. "
        "Options after the name go to the simulator (--help).",
    )
    sim.add_argument("simulator", choices=["board", "xarm"])
    sim.add_argument("simulator_args", nargs=argparse.REMAINDER)
    sim.set_defaults(handler=_sim)

    recover = sub.add_parser("recover", help="rebuild readable files from crashed .partial trials")
    recover.add_argument("session", type=Path)
    recover.set_defaults(handler=_recover)

    _label_parser(sub)
    _dataset_parser(sub)
    _analyze_parser(sub)
    return p


# (option, type, help) of each automatic-labeller threshold; the names are the fields of
# datasets.autolabel.AutoLabelConfig, whose docstring explains the method.
LABEL_THRESHOLDS = (
    ("release_drop_fraction", float, "separation: force fall after release_fired (0.5)"),
    ("release_window_s", float, "separation: how long after the release to look (0.3 s)"),
    ("carry_force_n", float, "failure: force the load cell must first carry (0.5 N)"),
    ("empty_force_n", float, "failure: force below which the fingers carry nothing (0.25 N)"),
    ("empty_hold_s", float, "failure: how long it must stay empty (0.2 s)"),
    ("ring_samples", int, "failure: the force's running median over this many (15)"),
    ("held_fraction", float, "separation without a release: tactile/IR kept (0.6)"),
    ("held_window_s", float, "separation without a release: window either side (0.2 s)"),
    ("ir_empty_fraction", float, "failure fallback: IR below this of its level (0.1)"),
    ("tactile_empty_counts", float, "failure fallback: tactile below this (20 counts)"),
    ("slope_samples", int, "slip: samples in the centred slope window (15)"),
    ("ir_slip_rate", float, "slip: IR falling faster than this for its level (0.6 /s)"),
    ("tactile_slip_rate", float, "slip: tactile falling faster than this for its level (2.5 /s)"),
    ("ir_floor_counts", float, "slip: IR's level is counted above this (20 counts)"),
    ("tactile_floor_counts", float, "slip: tactile's level is counted above this (5 counts)"),
    ("slip_min_force_n", float, "slip: load cell must carry at least this (0.3 N)"),
    ("merge_gap_s", float, "slip: merge runs closer than this (0.05 s)"),
    ("min_slip_s", float, "slip: drop runs shorter than this (0.03 s)"),
    ("min_drop_counts", float, "slip: IR + tactile must fall at least this (8 counts)"),
    ("onset_margin_counts", float, "slip: start where a signal left its level by this (3)"),
)


def _label_parser(sub) -> None:
    label = sub.add_parser(
        "label",
        usage="rig label [plot | review] SESSION [options]",
        help="label trials: propose, score against truth, plot, review",
        description="`rig label SESSION` proposes labels (slip intervals, separation, "
        "failure) for every finished trial from the load cell, /events, IR and tactile, "
        "and writes labels/trial-NNNN.json; labels a person reviewed are never "
        "overwritten. `rig label plot SESSION` writes a PNG per trial to check them; "
        "`rig label review SESSION --trial N --reviewer NAME` records a person's labels "
        "(times in seconds since the trial's start, as on the plots).",
    )
    label.add_argument(
        "target",
        nargs="+",
        metavar="[plot | review] SESSION",
        help="a session folder, after `plot` or `review` for those actions",
    )
    label.add_argument(
        "--trial", type=int, action="append", metavar="N", help="only trial N (repeatable)"
    )
    label.add_argument(
        "--score", action="store_true", help="score the labels against /sim/truth (simulation)"
    )
    label.add_argument(
        "--config", type=Path, metavar="FILE", help="labeller thresholds from a TOML or JSON file"
    )
    auto = label.add_argument_group("labeller thresholds (defaults in parentheses)")
    for name, kind, text in LABEL_THRESHOLDS:
        auto.add_argument(
            f"--{name.replace('_', '-')}", dest=name, type=kind, metavar="V", help=text
        )
    plot = label.add_argument_group("plot")
    plot.add_argument("--out", type=Path, help="folder for the PNGs (default SESSION/labels/plots)")
    review = label.add_argument_group("review (a person's labels)")
    review.add_argument("--reviewer", metavar="NAME", help="who reviewed the labels")
    review.add_argument(
        "--slip", action="append", metavar="START:END", help="a slip interval, s (repeatable)"
    )
    review.add_argument("--no-slip", action="store_true", help="the trial has no slip")
    review.add_argument("--separation", type=float, metavar="S", help="separation time, s")
    review.add_argument("--failure", type=float, metavar="S", help="failure time, s")
    review.add_argument("--held", action="store_true", help="neither separation nor failure")
    review.add_argument("--reject", metavar="REASON", help="the trial fails review")
    review.add_argument("--note", help="a note kept with the labels")
    label.set_defaults(handler=_label)


def _dataset_parser(sub) -> None:
    dataset = sub.add_parser(
        "dataset",
        help="build a training dataset from labelled sessions",
        description="`rig dataset build SESSION... --out DIR` aligns every labelled trial "
        "to the 150 Hz board timeline, adds the camera features and writes one Parquet "
        "table per split and manifest.json. Split by trial (--seed, stratified by "
        "outcome) or by whole session (--train/--val/--test SESSION...).",
    )
    dataset.add_argument("action", choices=["build"], help="what to do")
    dataset.add_argument("sessions", nargs="*", type=Path, metavar="SESSION")
    dataset.add_argument("--out", type=Path, required=True, help="new folder for the dataset")
    for split in ("train", "val", "test"):
        dataset.add_argument(
            f"--{split}", nargs="+", type=Path, metavar="SESSION", help=f"sessions for {split}"
        )
    dataset.add_argument(
        "--plant",
        nargs="+",
        type=Path,
        metavar="SESSION",
        help="sessions of real-plant trials: a fourth set, by session only",
    )
    dataset.add_argument("--seed", type=int, help="seed of the split by trial (default 0)")
    dataset.add_argument(
        "--fractions",
        nargs=3,
        type=float,
        metavar=("TRAIN", "VAL", "TEST"),
        help="split fractions by trial (default 0.7 0.15 0.15)",
    )
    dataset.add_argument(
        "--skip-bad",
        action="store_true",
        help="leave out trials that cannot be used (listed in the manifest) instead of refusing",
    )
    dataset.add_argument(
        "--config", type=Path, help="TOML/JSON with [camera], [qa], [split] settings"
    )
    dataset.add_argument("--workers", type=int, help="processes (default 2)")
    dataset.add_argument(
        "--overwrite", action="store_true", help="write into a folder that is not empty"
    )
    dataset.set_defaults(handler=_dataset)


def _analyze_parser(sub) -> None:
    analyze = sub.add_parser(
        "analyze",
        help="grasp-state classifiers and the paper's evaluation",
        description="Train and evaluate random-forest and LSTM grasp-state models on a "
        "dataset from `rig dataset build`, and reproduce the paper's ablation and sensor "
        "combinations. Each writes a Markdown report with PNG figures.",
    )
    actions = analyze.add_subparsers(title="actions", metavar="ACTION", dest="action")
    sensors = "imu, ir, tension, tactile, camera_com, camera_regions, camera_pixels, camera_pca"
    train = actions.add_parser(
        "train",
        help="fit one model on the training split",
        description="Fit a model on --dataset's training split, score it on the validation "
        "split and write it to the --out folder (skops or state_dict, model.json, report.md).",
    )
    train.add_argument("--dataset", type=Path, required=True, help="dataset folder")
    train.add_argument(
        "--sensors", required=True, help=f"sensors joined with +, e.g. imu+tension ({sensors})"
    )
    train.add_argument("--model", choices=["rf", "lstm"], default="rf", help="default rf")
    train.add_argument("--out", type=Path, required=True, help="new folder for the model")
    evaluate = actions.add_parser(
        "evaluate",
        help="score a model on one split of a dataset",
        description="Predict every sample of --split, then write per-class scores, event "
        "counts, a confusion matrix and per-trial timelines (default MODEL/evaluate-…).",
    )
    evaluate.add_argument("model_dir", type=Path, metavar="MODEL", help="model folder")
    evaluate.add_argument("--dataset", type=Path, required=True, help="dataset folder")
    evaluate.add_argument("--split", default="test", help="train, val, test or plant (test)")
    evaluate.add_argument("--out", type=Path, help="report folder")
    ablation = actions.add_parser(
        "ablation",
        help="one model per single sensor, F1 per state (the paper's ablation)",
        description="Fit one model per sensor and tabulate per-state F1 on --split, or the "
        "mean over --folds K folds of the training and validation trials (split by trial).",
    )
    ablation.add_argument("--dataset", type=Path, required=True, help="dataset folder")
    ablation.add_argument("--split", default="val", help="split to score on (val)")
    ablation.add_argument("--folds", type=int, default=0, help="cross-validation folds (0: none)")
    ablation.add_argument("--out", type=Path, help="report folder (reports/<dataset>-ablation)")
    combos = actions.add_parser(
        "combos",
        help="the paper's twelve sensor combinations: events on test and plant",
        description="Fit each combination on the training split; tabulate the event counts "
        "on the test and (where the dataset has one) plant split in the paper's layout, "
        "RF with the LSTM in brackets, and per-class F1.",
    )
    combos.add_argument("--dataset", type=Path, required=True, help="dataset folder")
    combos.add_argument(
        "--sensors", action="append", metavar="SET", help="a combination instead (repeatable)"
    )
    combos.add_argument(
        "--plant",
        type=Path,
        metavar="DATASET",
        help="a dataset of real-plant trials: all its trials are the Plant Data column",
    )
    combos.add_argument("--out", type=Path, help="report folder (reports/<dataset>-combos)")
    for action in (ablation, combos):
        action.add_argument(
            "--model",
            choices=["rf", "lstm", "both"],
            help="default both where PyTorch is installed, else rf",
        )
    for action in (train, evaluate, ablation, combos):
        action.add_argument(
            "--jobs", type=int, default=-1, help="processes/threads (-1: all cores)"
        )
        action.add_argument(
            "--filter", type=int, help="majority-vote window on predictions (rf 0, lstm 15)"
        )
        action.add_argument(
            "--overwrite", action="store_true", help="write into a folder that is not empty"
        )
        action.set_defaults(handler=_analyze)
    for action in (evaluate, combos):
        action.add_argument("--trials", type=int, default=6, help="per-trial timelines to draw (6)")
    for action in (train, ablation, combos):
        action.add_argument("--seed", type=int, default=0, help="seed of every model (0)")
        rf = action.add_argument_group(
            "random forest (the paper's forest; --stride 1 --max-samples 1 fits every window)"
        )
        rf.add_argument("--trees", type=int, default=100, help="n_estimators (100)")
        rf.add_argument("--stride", type=int, default=5, help="keep every Nth training window (5)")
        rf.add_argument(
            "--max-samples",
            type=float,
            default=0.5,
            help="fraction of the training rows each tree draws (0.5)",
        )
        rf.add_argument("--window", type=int, default=25, help="FFT window, samples (25)")
        lstm = action.add_argument_group("LSTM (defaults: the paper's)")
        lstm.add_argument("--epochs", type=int, default=30, help="epochs (30)")
        lstm.add_argument("--lr", type=float, default=5e-4, help="learning rate (5e-4)")
        lstm.add_argument("--hidden", type=int, default=32, help="hidden units (32)")
        lstm.add_argument("--batch", type=int, default=256, help="batch size (256)")
        lstm.add_argument(
            "--lstm-subsample",
            type=int,
            default=1,
            metavar="N",
            help="each epoch trains on a fresh random 1/N of the sequences (1: all)",
        )
        lstm.add_argument(
            "--device", default="auto", help="cpu, cuda, cuda:N or auto: a GPU if present (auto)"
        )
    analyze.set_defaults(handler=_analyze_help(analyze))


def _analyze_help(parser):
    def show(args, console: Console) -> int:
        parser.print_help()
        return EXIT_USAGE

    return show


def _analyze(args, console: Console) -> int:
    from rig.commands.analyze import analyze_command

    return analyze_command(args, console)


def _run(args, console: Console) -> int:
    from rig.commands.run import run_command

    return run_command(args, console)


def _protocols(args, console: Console) -> int:
    from protocols import PROTOCOLS

    for spec in PROTOCOLS.values():
        console.print(f"[bold]{spec.name:<6}[/] {spec.summary}")
    return 0


def _inspect(args, console: Console) -> int:
    from rig.commands.inspect import inspect_command

    return inspect_command(args.session, console)


def _check(args, console: Console) -> int:
    from rig.commands.check import check_command

    return check_command(args, console)


def _calibrate(args, console: Console) -> int:
    from rig.commands.calibrate import calibrate_command

    return calibrate_command(args, console)


def _sim(args, console: Console) -> int:
    from rig.commands.sim import sim_command

    return sim_command(args, console)


def _recover(args, console: Console) -> int:
    from rig.commands.recover import recover_command

    return recover_command(args.session, console)


def _label(args, console: Console) -> int:
    from rig.commands.label import label_command

    return label_command(args, console)


def _dataset(args, console: Console) -> int:
    from rig.commands.dataset import dataset_command

    return dataset_command(args, console)


if __name__ == "__main__":
    sys.exit(main())
