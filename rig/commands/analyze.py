"""`rig analyze`: train and evaluate grasp-state models, the ablation and the combinations."""

import time
from pathlib import Path

from rich.console import Console
from rich.markup import escape

from rig.errors import ConfigError, RigError

EXIT_USAGE = 2

ACTIONS = ("train", "evaluate", "ablation", "combos")


def analyze_command(args, console: Console) -> int:
    handler = {"train": _train, "evaluate": _evaluate, "ablation": _ablation, "combos": _combos}
    try:
        if args.jobs == 0:
            raise ConfigError("--jobs is a number of processes (-1: every core), not 0")
        return handler[args.action](args, console)
    except RigError as e:
        # printed here, escaped: messages name `.[lstm]` and `[camera]`, which rich
        # markup would otherwise swallow
        console.print(f"[bold red]error:[/] {escape(str(e))}", soft_wrap=True)
        return EXIT_USAGE


def _log(console: Console):
    return lambda line: console.print(line, soft_wrap=True, markup=False)


def forest_config(args):
    from analysis.forest import ForestConfig

    return ForestConfig(
        n_estimators=args.trees,
        max_samples=args.max_samples,
        stride=args.stride,
        window=args.window,
        filter=args.filter if args.filter is not None else 0,
        seed=args.seed,
    )


def lstm_config(args):
    from analysis.lstm import LSTMConfig

    return LSTMConfig(
        hidden=args.hidden,
        lr=args.lr,
        epochs=args.epochs,
        batch=args.batch,
        subsample=args.lstm_subsample,
        filter=args.filter if args.filter is not None else 15,
        seed=args.seed,
        device=args.device,
    )


def configs(args, console: Console, default_both: bool = True) -> dict:
    """{kind: config} for --model rf, lstm or both (default: both where torch is installed)."""
    from analysis.lstm import INSTALL_HINT, has_torch, torch_module

    model = args.model
    if model is None:
        model = "both" if default_both and has_torch() else "rf"
        if default_both and model == "rf":
            console.print(f"note: LSTM left out, PyTorch is not installed ({INSTALL_HINT})")
    kinds = ("rf", "lstm") if model == "both" else (model,)
    if "lstm" in kinds:
        torch_module()  # one-line error naming the extra, before any work
    make = {"rf": forest_config, "lstm": lstm_config}
    return {k: make[k](args) for k in kinds}


def _out_folder(path: Path, overwrite: bool) -> Path:
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"--out {path} is a file, not a folder")
    if path.exists() and any(path.iterdir()) and not overwrite:
        raise ConfigError(f"{path} is not empty; choose another --out (or pass --overwrite)")
    path.mkdir(parents=True, exist_ok=True)
    return path


def _train(args, console: Console) -> int:
    from analysis import fit, load_data, save, sensor_set
    from analysis.report import write_model_report

    sensors = sensor_set(args.sensors)
    if args.model == "both":
        raise ConfigError("train makes one model: --model rf or --model lstm")
    config = configs(args, console, default_both=False)[args.model or "rf"]
    data = load_data(args.dataset)
    model = fit(data, sensors, args.model or "rf", config, jobs=args.jobs, log=_log(console))
    folder = save(model, args.out, overwrite=args.overwrite)
    write_model_report(model, folder)
    val = model.meta["training"].get("val")
    if val:
        f1 = ", ".join(f"{c} {v['f1']:.3f}" for c, v in val["metrics"]["per_class"].items())
        console.print(f"validation F1: {f1}")
    console.print(f"model in {folder} ({model.meta['training']['fit_seconds']:.1f} s to fit)")
    return 0


def _evaluate(args, console: Console) -> int:
    from analysis import check_features, evaluate, load, load_data
    from analysis.report import write_evaluation_report

    model = load(args.model_dir)
    data = load_data(args.dataset)
    check_features(model, data)
    data.split(args.split)
    start = time.perf_counter()
    ev = evaluate(model, data, args.split, jobs=args.jobs, filter_window=args.filter)
    seconds = time.perf_counter() - start
    name = data.info["name"]
    out = _out_folder(
        args.out or Path(args.model_dir) / f"evaluate-{name}-{args.split}", args.overwrite
    )
    report = write_evaluation_report(model, ev, out, name, seconds, args.trials)
    f1 = ", ".join(f"{c} {v['f1']:.3f}" for c, v in ev.metrics["per_class"].items())
    console.print(f"{args.split}: F1 {f1}")
    counts = ", ".join(f"{k} {v}" for k, v in ev.events["counts"].items())
    console.print(f"events: {counts}")
    console.print(f"report: {report}")
    return 0


def _ablation(args, console: Console) -> int:
    from analysis import ablation, load_data
    from analysis.report import write_ablation_report

    if args.folds == 1 or args.folds < 0:
        raise ConfigError("--folds is 0 (score on --split) or at least 2")
    cfgs = configs(args, console)
    data = load_data(args.dataset)
    out = _out_folder(args.out or Path("reports") / f"{data.info['name']}-ablation", args.overwrite)
    result = ablation(
        data,
        cfgs,
        split=args.split,
        folds=args.folds,
        seed=args.seed,
        jobs=args.jobs,
        log=_log(console),
    )
    report = write_ablation_report(result, out, data)
    console.print(
        f"ablation of {len(result['sensors'])} sensors in {result['timing']['seconds']} s"
    )
    console.print(f"report: {report}")
    return 0


def _combos(args, console: Console) -> int:
    from analysis import PAPER_COMBINATIONS, combos, load_data, sensor_set
    from analysis.report import write_combos_report

    cfgs = configs(args, console)
    combinations = (
        tuple(sensor_set(s) for s in args.sensors) if args.sensors else PAPER_COMBINATIONS
    )
    data = load_data(args.dataset)
    if args.plant:
        from analysis.data import with_plant

        uses_pca = any("camera_pca" in c.names for c in combinations)
        data = with_plant(data, load_data(args.plant), uses_pca)
    out = _out_folder(args.out or Path("reports") / f"{data.info['name']}-combos", args.overwrite)
    result = combos(data, cfgs, combinations, jobs=args.jobs, log=_log(console))
    report = write_combos_report(result, data, out, args.trials)
    console.print(
        f"{len(combinations)} combinations × {len(cfgs)} model(s) in "
        f"{result['timing']['seconds']} s"
    )
    console.print(f"report: {report}")
    return 0
