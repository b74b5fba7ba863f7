"""`rig label`: propose labels, score them against truth, plot them, review them."""

import argparse
import math
from pathlib import Path

from rich.console import Console
from rich.table import Table

from rig.commandline import Command, add_config_options, config_from_options
from rig.errors import ConfigError

ACTIONS = ("plot", "review", "serve")
# the help of each automatic-labeller threshold; the names and defaults are the fields of
# datasets.autolabel.AutoLabelConfig, whose docstring explains the method
THRESHOLD_HELP = {
    "release_drop_fraction": "separation: force fall after release_fired",
    "release_window_s": "separation: how long after the release to look, s",
    "carry_force_n": "failure: force the load cell must first carry, N",
    "empty_force_n": "failure: force below which the fingers carry nothing, N",
    "empty_hold_s": "failure: how long it must stay empty, s",
    "ring_samples": "failure: the force's running median over this many samples",
    "held_fraction": "separation without a release: tactile/IR kept, fraction",
    "held_window_s": "separation without a release: window either side, s",
    "gone_ir_fraction": "release as the fruit left: IR after the drop below this of before",
    "before_drop_samples": "release as the fruit left: IR's level before, samples",
    "ir_empty_fraction": "failure fallback: IR above its floor below this of its level",
    "tactile_empty_counts": "failure fallback: tactile below this, counts",
    "slope_samples": "slip: samples in the centred slope window",
    "ir_slip_rate": "slip: IR falling faster than this for its level (at a steady load), /s",
    "ir_shear_per_newton": "slip: and faster by this per N/s the load rises (the pads' shear), /N",
    "tactile_slip_rate": "slip: tactile falling faster than this for its level, /s",
    "ir_floor_counts": "slip: IR's level is counted above this, counts",
    "tactile_floor_counts": "slip: tactile's level is counted above this, counts",
    "slip_min_force_n": "slip: load cell must carry at least this, N",
    "merge_gap_s": "slip: merge runs closer than this, s",
    "min_slip_s": "slip: drop runs shorter than this, s",
    "min_drop_counts": "slip: IR + tactile must fall at least this, counts",
    "onset_margin_counts": "slip: start where a signal left its level by this, counts",
}
DESCRIPTION = (
    "`rig label SESSION` proposes labels (slip intervals, separation, failure) for every "
    "finished trial from the load cell, /events, IR and tactile, and writes "
    "labels/trial-NNNN.json; labels a person reviewed are never overwritten. `rig label "
    "plot SESSION` writes a PNG per trial to check them; `rig label review SESSION --trial "
    "N --reviewer NAME` records a person's labels (times in seconds since the trial's "
    "start, as on the plots); `rig label serve SESSION` opens the same review in a browser "
    "page on 127.0.0.1."
)


def _arguments(label: argparse.ArgumentParser) -> None:
    from datasets.autolabel import AutoLabelConfig

    label.add_argument(
        "target",
        nargs="+",
        metavar="[plot | review | serve] SESSION",
        help="a session folder, after `plot`, `review` or `serve` for those actions",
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
    add_config_options(auto, {"labeller": AutoLabelConfig}, THRESHOLD_HELP)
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
    serve = label.add_argument_group("serve (review in a browser; --reviewer fills in the name)")
    serve.add_argument(
        "--port", type=int, metavar="N", help="port on 127.0.0.1 (default: a free one)"
    )


def _label_command(args: argparse.Namespace, console: Console) -> int:
    action, session = _target(args.target)
    if action == "plot":
        return _plot(session, args, console)
    if action == "review":
        return _review(session, args, console)
    if action == "serve":
        return _serve(session, args, console)
    return _auto(session, args, console)


def _target(target: list[str]) -> tuple[str, Path]:
    if len(target) == 1:
        return "auto", Path(target[0])
    if len(target) == 2 and target[0] in ACTIONS:
        return target[0], Path(target[1])
    raise ConfigError(
        "give `rig label SESSION`, or `rig label plot`, `review` or `serve` and the SESSION"
    )


def labeller_config(args: argparse.Namespace):
    """The labeller's thresholds: its defaults, then `--config FILE`, then the options."""
    from datasets.autolabel import AutoLabelConfig

    config = AutoLabelConfig.from_file(args.config) if args.config else AutoLabelConfig()
    return config_from_options(args, config)


def _auto(session: Path, args, console: Console) -> int:
    from datasets.labelling import label_session
    from datasets.score import SessionScore

    if args.reviewer:
        raise ConfigError("--reviewer goes with `rig label review SESSION --trial N`")
    _refuse_review_options(args)
    config = labeller_config(args)
    _labels_folder(session)
    results = label_session(session, config, args.trial, score=args.score)
    for r in results:
        if r.labels is None:
            console.print(f"trial {r.trial:04d}: {r.message}", markup=False, soft_wrap=True)
            continue
        lab = r.labels
        slips = f" after {len(lab.slips)} slip(s)" if lab.slips else ""
        extra = f"; {r.message}" if r.message else ""
        console.print(
            f"trial {r.trial:04d}: {lab.outcome}{slips} — {r.status}, revision {lab.revision}"
            f" ({lab.labeller}){extra}",
            markup=False,
            soft_wrap=True,
        )
    if not results:
        console.print("no finished trials to label")
    if args.score:
        scores = [r.score for r in results if r.score is not None]
        console.print(_score_table(scores))
        console.print(_score_summary(SessionScore(scores)), soft_wrap=True)
    corrupt = [r.trial for r in results if r.status == "corrupt"]
    if corrupt:
        console.print(
            f"{len(corrupt)} trial file(s) corrupt, not labelled: trial "
            f"{', '.join(map(str, corrupt))}; `rig inspect {session}` shows every file's "
            f"state, and `rig run --resume {session}` records those trials again",
            markup=False,
            soft_wrap=True,
        )
        return EXIT_FAULT
    return 0


EXIT_FAULT = 1  # the command ran, but some trials could not be done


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
    from datasets.errors import LabelError
    from datasets.labelling import trial_files, verified_trial_file
    from datasets.labels import read_labels
    from datasets.plots import plot_trial
    from datasets.trialdata import read_trial
    from rig.folders import check_writable

    out_dir = Path(args.out) if args.out else session / "labels" / "plots"
    files = trial_files(session, args.trial)
    check_writable(out_dir, "--out" if args.out else "the session's labels/plots folder")
    failed = 0
    for n, path in files:
        try:
            verified_trial_file(session, path)
            labels = read_labels(session, n)
        except LabelError as e:
            console.print(f"trial {n:04d}: {e}", markup=False, soft_wrap=True)
            failed += 1
            continue
        png = plot_trial(read_trial(path, truth=True), labels, out_dir / f"trial-{n:04d}.png")
        note = "" if labels is not None else " (no labels yet: run `rig label` first)"
        console.print(f"trial {n:04d}: {png}{note}", markup=False, soft_wrap=True)
    return EXIT_FAULT if failed else 0


def _labels_folder(session: Path) -> None:
    """Refuse a session that is not one, or whose labels folder cannot be written."""
    from acquisition.session import open_session
    from datasets.labels import LABELS_DIR
    from rig.folders import check_writable

    check_writable(open_session(session).path / LABELS_DIR, "the labels folder")


def _refuse_review_options(args) -> None:
    given = [
        flag
        for flag, value in (
            ("--slip", args.slip),
            ("--no-slip", args.no_slip),
            ("--separation", args.separation),
            ("--failure", args.failure),
            ("--held", args.held),
            ("--reject", args.reject),
            ("--note", args.note),
        )
        if value not in (None, False)
    ]
    if given:
        raise ConfigError(
            f"{', '.join(given)} go with `rig label review SESSION --trial N --reviewer NAME`"
        )


def _review(session: Path, args, console: Console) -> int:
    from datasets.labelling import review_trial

    _labels_folder(session)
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
        f"revision {labels.revision}",
        markup=False,
        soft_wrap=True,
    )
    return 0


def _serve(session: Path, args, console: Console) -> int:
    import signal

    from datasets.review.server import serve

    def stop(signum, frame):
        raise KeyboardInterrupt  # SIGTERM stops it as Ctrl-C does

    server = serve(session, port=args.port or 0, reviewer=args.reviewer or "")
    # Ctrl-C too, as `rig run` does: a process started in the background of a script
    # inherits SIGINT ignored, and Python then never raises KeyboardInterrupt
    stops = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, stop) for s in stops}
    try:
        with server:
            # the address printed is when a user (or a script) may press Ctrl-C: it stops
            # the server cleanly from there on, even while the line is still being written
            try:
                console.print(
                    f"reviewing {server.app.session_dir} — open this address (Ctrl-C stops):"
                )
                first = f"&trial={args.trial[0]}" if args.trial else ""  # the page opens on it
                console.print(server.url + first, soft_wrap=True, highlight=False)
                server.serve_forever()
            except KeyboardInterrupt:
                console.print("stopped; the reviewed labels are in labels/")
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 0


def _interval(text: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(":"))
    except ValueError:
        raise ConfigError(f"--slip {text!r}: give START:END in seconds, e.g. 2.45:3.01") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ConfigError(f"--slip {text!r}: START and END are times in seconds")
    if b <= a:
        raise ConfigError(f"--slip {text!r}: END must come after START")
    return a, b


LABEL = Command(
    name="label",
    help="label trials: propose, score against truth, plot, review (in a browser too)",
    description=DESCRIPTION,
    usage="rig label [plot | review | serve] SESSION [options]",
    arguments=_arguments,
    run=_label_command,
)
