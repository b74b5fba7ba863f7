"""`rig dataset build`: labelled sessions to a Parquet dataset with its manifest."""

import argparse
import time
from pathlib import Path
from typing import Any

from rich.console import Console

from rig.commandline import Command, add_config_options
from rig.errors import ConfigError

DESCRIPTION = (
    "`rig dataset build SESSION... --out DIR` aligns every labelled trial to the 150 Hz "
    "board timeline, adds the camera features and writes one Parquet table per split and "
    "manifest.json. Split by trial (--seed, stratified by outcome) or by whole session "
    "(--train/--val/--test SESSION...)."
)


def _arguments(dataset: argparse.ArgumentParser) -> None:
    from datasets.build import BuildConfig

    dataset.add_argument("action", choices=["build"], help="what to do")
    dataset.add_argument("sessions", nargs="*", type=Path, metavar="SESSION")
    dataset.add_argument("--out", type=Path, required=True, help="new folder for the dataset")
    # "extend": `--train A --train B` is A and B; with argparse's default the last one
    # given would replace the first, and a split would silently lose its sessions
    for split in ("train", "val", "test"):
        dataset.add_argument(
            f"--{split}",
            nargs="+",
            action="extend",
            type=Path,
            metavar="SESSION",
            help=f"sessions for {split} (repeatable)",
        )
    dataset.add_argument(
        "--plant",
        nargs="+",
        action="extend",
        type=Path,
        metavar="SESSION",
        help="sessions of real-plant trials: a fourth set, by session only (repeatable)",
    )
    add_config_options(
        dataset,
        {"build": BuildConfig},
        {"seed": "seed of the split by trial", "workers": "processes"},
    )
    fractions = " ".join(f"{f:g}" for f in BuildConfig().fractions)
    dataset.add_argument(
        "--fractions",
        nargs=3,
        type=float,
        metavar=("TRAIN", "VAL", "TEST"),
        help=f"split fractions by trial ({fractions})",
    )
    dataset.add_argument(
        "--per-outcome",
        action="append",
        metavar="SPLIT=N",
        help="of a split given by session, only the first N trials ending in a failed grasp "
        "and the first N ending in a successful pick (the paper's sets: test=25, plant=15); "
        "its other trials are left out and listed in the manifest (repeatable)",
    )
    dataset.add_argument(
        "--skip-bad",
        action="store_true",
        help="leave out trials that cannot be used (listed in the manifest) instead of refusing",
    )
    dataset.add_argument(
        "--config", type=Path, help="TOML/JSON with [camera], [qa], [split] settings"
    )
    dataset.add_argument(
        "--overwrite", action="store_true", help="write into a folder that is not empty"
    )


def _dataset_command(args: argparse.Namespace, console: Console) -> int:
    if args.action != "build":
        raise ConfigError(f"unknown dataset action {args.action!r}; try `rig dataset build`")
    from datasets.build import build_dataset
    from datasets.errors import BadInputError
    from datasets.splits import SESSION_ONLY_SPLITS, SPLITS

    config = build_config(args)
    by_session = {
        s: getattr(args, s) for s in (*SPLITS, *SESSION_ONLY_SPLITS) if getattr(args, s, None)
    }
    if by_session and args.sessions:
        raise ConfigError(
            "give sessions either positionally (split by trial, --seed) or with "
            "--train/--val/--test/--plant (split by session), not both"
        )
    if config.per_outcome and not by_session:
        raise ConfigError(
            "--per-outcome takes trials from sessions given by split: use "
            "--train/--val/--test/--plant SESSION... (a split by trial is stratified by outcome)"
        )
    if (args.seed is not None or args.fractions) and by_session:
        raise ConfigError("--seed and --fractions split by trial; they do not go with --train")
    if by_session and not by_session.get("train"):
        raise ConfigError("a dataset by session needs a training split: give --train SESSION...")
    from rig.folders import check_writable

    check_writable(args.out, "--out")
    start = time.perf_counter()
    try:
        manifest = build_dataset(
            args.out,
            sessions=args.sessions,
            by_session=by_session or None,
            config=config,
            skip_bad=args.skip_bad,
            overwrite=args.overwrite,
            log=lambda line: console.print(line, soft_wrap=True, markup=False),
        )
    except BadInputError as e:
        raise ConfigError(
            f"{e.listing}\npass --skip-bad to leave them out (the manifest then lists each and why)"
        ) from None
    seconds = time.perf_counter() - start
    for split, counts in manifest["splits"].items():
        classes = ", ".join(f"{k} {v}" for k, v in counts["classes"].items())
        console.print(
            f"{split:<5} {counts['trials']:>4} trials {counts['samples']:>8} samples  ({classes})",
            markup=False,
        )
        absent = [k for k, v in counts["classes"].items() if not v]
        if not counts["trials"]:
            console.print(f"note: the {split} split is empty (no session or fraction for it)")
        elif absent:
            console.print(
                f"note: the {split} split has no sample of {', '.join(absent)}",
                markup=False,
            )
    left_out = len(manifest["excluded"])
    trials = len(manifest["sources"])
    console.print(
        f"dataset in {args.out}: {trials} trials, {len(manifest['features'])} features, "
        f"{left_out} trial(s) left out; {seconds:.1f} s",
        markup=False,
    )
    return 0


def build_config(args):
    from dataclasses import replace

    from datasets.build import BuildConfig
    from datasets.camera_features import CameraConfig
    from datasets.sources import QAConfig, load_config_file

    config = BuildConfig()
    if args.config:
        data = load_config_file(Path(args.config))
        if not isinstance(data, dict) or not all(
            isinstance(data.get(t, {}), dict) for t in ("camera", "qa", "split")
        ):
            raise ConfigError(
                f"{args.config}: give [camera], [qa] and [split] as tables of settings"
            )
        unknown = sorted(set(data) - {"camera", "qa", "split", "not_features"})
        if unknown:
            raise ConfigError(
                f"{args.config}: unknown table(s) {', '.join(unknown)}; "
                "known: camera, qa, split, not_features"
            )
        split = data.get("split", {})
        try:
            settings: dict[str, Any] = {
                k: tuple(v) if isinstance(v, list) else v for k, v in data.get("qa", {}).items()
            }
            qa = QAConfig(**settings)
        except TypeError as e:
            raise ConfigError(f"{args.config} [qa]: {e}") from None
        try:
            config = replace(
                config,
                camera=CameraConfig.from_dict(data.get("camera", {})),
                qa=qa,
                seed=int(split.get("seed", config.seed)),
                fractions=tuple(float(f) for f in split.get("fractions", config.fractions)),
                not_features=tuple(data.get("not_features", config.not_features)),
                per_outcome=_quotas_from_table(split.get("per_outcome", {}), args.config),
            )
        except (TypeError, ValueError) as e:
            raise ConfigError(f"{args.config}: a setting has the wrong type ({e})") from None
    if args.seed is not None:
        config = replace(config, seed=args.seed)
    if not 0 <= config.seed < 2**63:
        raise ConfigError(f"the split seed is a whole number of 0 or more, not {config.seed}")
    if args.fractions:
        config = replace(config, fractions=tuple(args.fractions))
    if args.per_outcome:
        given = dict(config.per_outcome)
        given.update(_quota_option(item) for item in args.per_outcome)
        config = replace(config, per_outcome=tuple(given.items()))
    if args.workers is not None:
        if args.workers < 1:
            raise ConfigError("--workers must be at least 1")
        config = replace(config, workers=args.workers)
    return config


def _quota_option(item: str) -> tuple[str, int]:
    """`--per-outcome SPLIT=N` as (split, n)."""
    split, sep, n = item.partition("=")
    if not sep or not n.strip().isdigit() or int(n) < 1:
        raise ConfigError(
            f"--per-outcome {item}: give SPLIT=N with N a whole number of 1 or more "
            "(e.g. --per-outcome plant=15)"
        )
    return split.strip(), int(n)


def _quotas_from_table(table, source) -> tuple[tuple[str, int], ...]:
    """[split] per_outcome = {plant = 15} of a config file as (split, n) pairs."""
    if not isinstance(table, dict) or not all(
        isinstance(n, int) and not isinstance(n, bool) for n in table.values()
    ):
        raise ConfigError(f"{source} [split] per_outcome: give a table of split = N")
    return tuple(table.items())


DATASET = Command(
    name="dataset",
    help="build a training dataset from labelled sessions",
    description=DESCRIPTION,
    arguments=_arguments,
    run=_dataset_command,
)
