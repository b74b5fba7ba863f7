"""`rig label`: propose labels, score them against truth, plot them, review them."""

from pathlib import Path

from rich.console import Console
from rich.table import Table

from rig.errors import ConfigError

ACTIONS = ("plot", "review")


def label_command(args, console: Console) -> int:
    action, session = _target(args.target)
    if action == "plot":
        return _plot(session, args, console)
    if action == "review":
        return _review(session, args, console)
    return _auto(session, args, console)


def _target(target: list[str]) -> tuple[str, Path]:
    if len(target) == 1:
        return "auto", Path(target[0])
    if len(target) == 2 and target[0] in ACTIONS:
        return target[0], Path(target[1])
    raise ConfigError(
        "give `rig label SESSION`, `rig label plot SESSION` or `rig label review SESSION`"
    )


def labeller_config(args):
    from datasets.autolabel import AutoLabelConfig

    config = AutoLabelConfig.from_file(args.config) if args.config else AutoLabelConfig()
    given = {
        name: getattr(args, name)
        for name in AutoLabelConfig.__dataclass_fields__
        if getattr(args, name, None) is not None
    }
    return config.updated(given, where="the command line") if given else config


def _auto(session: Path, args, console: Console) -> int:
    from datasets.labelling import label_session
    from datasets.score import SessionScore

    if args.reviewer:
        raise ConfigError("--reviewer goes with `rig label review SESSION --trial N`")
    config = labeller_config(args)
    results = label_session(session, config, args.trial, score=args.score)
    for r in results:
        if r.labels is None:
            console.print(f"trial {r.trial:04d}: {r.message}")
            continue
        lab = r.labels
        slips = f" after {len(lab.slips)} slip(s)" if lab.slips else ""
        extra = f"; {r.message}" if r.message else ""
        console.print(
            f"trial {r.trial:04d}: {lab.outcome}{slips} — {r.status}, revision {lab.revision}"
            f" ({lab.labeller}){extra}"
        )
    if not results:
        console.print("no finished trials to label")
    if args.score:
        scores = [r.score for r in results if r.score is not None]
        console.print(_score_table(scores))
        console.print(_score_summary(SessionScore(scores)), soft_wrap=True)
    return 0


_SHORT = {"no_slip": "held", "failed_grasp": "failed", "successful_pick": "picked"}


def _ms(seconds: float | None) -> str:
    return "-" if seconds is None else f"{seconds * 1e3:.1f}"


def _score_table(scores) -> Table:
    table = Table(title="automatic labels against /sim/truth", title_justify="left")
    for col in ("trial", "agreement %", "truth", "labelled", "sep. err ms", "fail err ms", "slips"):
        table.add_column(col, justify="right" if col not in ("truth", "labelled") else "left")
    for s in scores:
        table.add_row(
            f"{s.trial:04d}",
            f"{100 * s.agreement:.2f}",
            _SHORT[s.true_outcome],
            _SHORT[s.outcome],
            _ms(s.separation_error_s),
            _ms(s.failure_error_s),
            f"{s.slips_found}/{s.slips_required}",
        )
    return table


def _score_summary(total) -> str:
    samples = sum(s.samples for s in total.trials)
    parts = [f"agreement {100 * total.agreement:.2f} % of {samples} samples"]
    for name, key in (("separation", "separation_error_s"), ("failure", "failure_error_s")):
        median = total.median_error_s(key)
        if median is not None:
            parts.append(
                f"{name} error median {_ms(median)} ms, max {_ms(total.max_error_s(key))} ms"
            )
    parts.append(f"slips > 100 ms found {total.slips_found}/{total.slips_required}")
    parts.append(f"outcomes wrong {total.outcome_mismatches}")
    return "\n".join(parts)


def _plot(session: Path, args, console: Console) -> int:
    from datasets.labelling import trial_files
    from datasets.labels import read_labels
    from datasets.plots import plot_trial
    from datasets.trialdata import read_trial

    out_dir = Path(args.out) if args.out else session / "labels" / "plots"
    for n, path in trial_files(session, args.trial):
        labels = read_labels(session, n)
        png = plot_trial(read_trial(path, truth=True), labels, out_dir / f"trial-{n:04d}.png")
        note = "" if labels is not None else " (no labels yet: run `rig label` first)"
        console.print(f"trial {n:04d}: {png}{note}")
    return 0


def _review(session: Path, args, console: Console) -> int:
    from datasets.labelling import review_trial

    if not args.reviewer:
        raise ConfigError("`rig label review` needs --reviewer NAME")
    if not args.trial or len(args.trial) != 1:
        raise ConfigError("`rig label review` needs exactly one --trial N")
    slips = None
    if args.no_slip:
        slips = []
    if args.slip:
        slips = [_interval(text) for text in args.slip]
    labels = review_trial(
        session,
        args.trial[0],
        args.reviewer,
        slips=slips,
        separation_s=args.separation,
        failure_s=args.failure,
        ends=args.held,
        reject=args.reject,
        note=args.note or "",
    )
    verdict = f"rejected: {labels.note}" if labels.qa == "fail" else labels.outcome
    console.print(
        f"trial {labels.trial:04d}: {verdict} — reviewed by {labels.labeller}, "
        f"revision {labels.revision}"
    )
    return 0


def _interval(text: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(":"))
    except ValueError:
        raise ConfigError(f"--slip {text!r}: give START:END in seconds, e.g. 2.45:3.01") from None
    if b <= a:
        raise ConfigError(f"--slip {text!r}: END must come after START")
    return a, b
