"""The operator console, driven through Textual's own pilot on the simulated rig."""

import asyncio
import json
import time

import pytest
from textual import events

from acquisition import open_trial
from protocols import PersonAtConsole, RunStopped, start_session
from protocols.commands.run import console_wanted
from protocols.console import OperatorConsole
from protocols.console.live import TRACES
from rig.errors import ConfigError
from tests.quickrig import FakeTimedOutput, quick_run

SIZE = (160, 48)
WAIT_S = 30.0  # bound on every wait: a condition that never comes fails the test


async def until(condition, timeout_s: float = WAIT_S) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {condition.__doc__ or condition}")
        await asyncio.sleep(0.005)


def press(app, *keys: str) -> None:
    """Key presses as the pilot sends them, without its wait for the whole process to idle.

    `Pilot.press` waits until the process stops using CPU (up to a second per key), which a
    live simulated rig never does; the keys take the same path through the app either way.
    """
    for key in keys:
        char = {"space": " ", "enter": "\r"}.get(key, key if len(key) == 1 else None)
        app.post_message(events.Key(key, char))


async def type_into(app, opener: str, *keys: str) -> None:
    """Open a text entry with its key, wait until it has the focus, then type."""
    press(app, opener)
    await until(lambda: app.focused is not None)
    press(app, *keys)
    await until(lambda: app.focused is None)


def drive(prepared, scenario):
    """Connect the rig, run the console under the pilot, play `scenario`, close the rig."""
    app = OperatorConsole(prepared.runner)

    async def main():
        async with app.run_test(size=SIZE) as pilot:
            await scenario(app, pilot)
            await until(lambda: not app._worker.is_alive())

    prepared.rig.connect()
    try:
        asyncio.run(main())
    finally:
        app.stop_runner("test over")
        prepared.rig.close()
        prepared.close()
    return app


def _events(path):
    return [m.data for m in open_trial(path).messages("/events")]


def test_release_key_fires_the_magnet_and_the_trial_ends_a_successful_pick(tmp_path, capsys):
    prepared = quick_run(tmp_path, "pick", n=1, seed=3)
    runner, rig = prepared.runner, prepared.rig
    # a gate: the run waits at the seat prompt, like the real rig
    runner.operator = PersonAtConsole(rig.person, confirms_seating=True)
    magnet = FakeTimedOutput(rig.magnet, time.perf_counter_ns)
    rig.magnet = magnet
    measured = {}

    async def scenario(app, pilot):
        await until(lambda: app.prompt is not None)
        press(app, "space")  # not in the pull: refused, and the console says why
        await until(lambda: "release refused" in app.message)
        assert "not while seating" in app.message
        press(app, "enter")  # seated
        await until(lambda: runner.phase == "pulling")
        measured["from"] = (time.monotonic(), app.redraws)
        await type_into(app, "m", "2", "enter")  # quick note: tomato damaged
        await until(lambda: "tomato damaged" in app.message)
        await type_into(app, "m", "n", "o", "t", "e", "enter")  # free text
        await until(lambda: "note on /events: note" in app.message)
        pressed = time.perf_counter_ns()
        press(app, "space")
        await until(lambda: magnet.released_at)
        measured["latency_ms"] = (magnet.released_at[0] - pressed) / 1e6
        await until(lambda: runner.results)  # the trial is over: redraws during it
        since, redraws = measured.pop("from")
        measured["redraw_hz"] = (app.redraws - redraws) / (time.monotonic() - since)

    app = drive(prepared, scenario)
    assert app.error is None
    file = prepared.session.trial_files()[0]
    outcome = open_trial(file).metadata["outcome"]
    assert outcome["result"] == "successful_pick"
    assert outcome["qa"] == "pass", outcome["qa_reason"]  # the console did not slow acquisition
    assert json.loads(outcome["notes"]) == ["tomato damaged", "note"]
    events = _events(file)
    marks = [e["detail"]["note"] for e in events if e["kind"] == "mark"]
    assert marks == ["tomato damaged", "note"]
    fired = [e for e in events if e["kind"] == "release_fired"]
    assert len(fired) == 1 and fired[0]["source"] == "console"
    journal = prepared.session.journal.entries()
    refused = [e for e in journal if e["kind"] == "release_refused"]
    assert refused and "seating" in refused[0]["reason"]
    assert [e["kind"] for e in journal if e["kind"] == "release_fired"] == ["release_fired"]
    # a deadline a person at the rig would notice missing, not a speed figure: a loaded
    # 2-core machine has taken 76 ms here (what it takes is printed below)
    assert measured["latency_ms"] <= 200, measured
    assert measured["redraw_hz"] > 0, measured  # the screen kept redrawing while it ran
    with capsys.disabled():
        print(
            f"\n  release key -> magnet command {measured['latency_ms']:.1f} ms; "
            f"screen {measured['redraw_hz']:.1f} redraws/s; runner side "
            f"{app.release_latencies_ms[0]:.1f} ms"
        )


def test_stop_ends_the_pull_at_once_and_a_re_run_supersedes_the_stopped_trial(tmp_path, capsys):
    prepared = quick_run(tmp_path, "pick", n=1, seed=4)
    runner, rig = prepared.runner, prepared.rig
    measured = {}

    async def scenario(app, pilot):
        await until(lambda: runner.phase == "pulling" and rig.arm.is_moving)
        pressed = time.perf_counter()
        press(app, "s")
        await until(lambda: not rig.arm.is_moving)
        measured["stop_ms"] = (time.perf_counter() - pressed) * 1e3
        await until(lambda: app.question is not None)
        measured["safe"] = (rig.valve.engaged, rig.magnet.engaged)
        assert "operator pressed stop" in app.question.reason
        press(app, "a")  # re-run
        await until(lambda: runner.phase == "pulling" and runner.results)
        press(app, "r")

    app = drive(prepared, scenario)
    assert app.error is None
    assert measured["stop_ms"] <= 200, measured
    assert measured["safe"] == (False, True)  # valve released, magnet engaged: sim.toml
    session = prepared.session
    first, rerun = session.path / "trial-0001.mcap", session.path / "trial-0001.r2.mcap"
    stopped = open_trial(first).metadata["outcome"]
    assert stopped["status"] == "aborted" and stopped["reason"] == "operator pressed stop"
    assert session.trial_files() == [rerun]
    assert session.superseded_files() == [first]
    assert open_trial(rerun).metadata["outcome"]["result"] == "successful_pick"
    assert open_trial(rerun).metadata["trial"]["supersedes"] == "trial-0001.mcap"
    journal = session.journal.entries()
    decision = next(e for e in journal if e["kind"] == "operator_decision")
    assert decision["choice"] == "rerun" and decision["reason"] == "operator pressed stop"
    started = [e for e in journal if e["kind"] == "trial_started"]
    assert [(e["file"], e["supersedes"]) for e in started] == [
        ("trial-0001.mcap.partial", ""),
        ("trial-0001.r2.mcap.partial", "trial-0001.mcap"),
    ]
    with capsys.disabled():
        print(f"\n  stop key -> arm stopped {measured['stop_ms']:.1f} ms")


def test_pause_holds_after_the_trial_and_a_new_tomato_goes_into_the_next(tmp_path):
    # unpaced virtual time: the seat prompt is the gate that makes the timing certain
    prepared = quick_run(tmp_path, "slip", n=2, seed=5, realtime=False)
    runner, rig = prepared.runner, prepared.rig
    runner.operator = PersonAtConsole(rig.person, confirms_seating=True)
    seen = {}

    async def scenario(app, pilot):
        await until(lambda: app.prompt is not None and app.prompt.trial == 1)
        press(app, "p", "enter")  # pause after trial 1, then seat it
        await until(lambda: runner.phase == "paused")
        clock = rig.clock.now_ns()
        await asyncio.sleep(0.3)
        seen["held"] = (runner.phase, rig.clock.now_ns() == clock, len(runner.results))
        seen["prompt"] = str(app.query_one("#prompt").render())
        await type_into(app, "t", "k", "4", "2", "enter")  # a new tomato while paused
        await until(lambda: "tomato 'k42'" in app.message)
        press(app, "p")  # go on
        await until(lambda: app.prompt is not None and app.prompt.trial == 2)
        press(app, "enter")

    app = drive(prepared, scenario)
    assert app.error is None
    assert seen["held"] == ("paused", True, 1)
    assert "paused" in seen["prompt"]
    files = prepared.session.trial_files()
    assert [open_trial(f).metadata["trial"]["specimen_id"] for f in files] == ["", "k42"]
    kinds = [e["kind"] for e in prepared.session.journal.entries()]
    assert kinds.index("paused") > kinds.index("trial_finished")
    assert kinds.index("specimen_declared") < kinds.index("resumed") < len(kinds) - 1
    assert kinds[-1] == "session_finished"


def test_ctrl_c_in_the_console_stops_the_arm_and_the_journal_says_why(tmp_path):
    prepared = quick_run(tmp_path, "pick", n=2, seed=6)
    runner, rig = prepared.runner, prepared.rig

    async def scenario(app, pilot):
        await until(lambda: runner.phase == "pulling")
        press(app, "ctrl+c")

    app = drive(prepared, scenario)
    assert isinstance(app.error, RunStopped) and str(app.error) == "Ctrl-C"
    assert not rig.arm.is_moving
    last = prepared.session.journal.entries()[-2:]
    assert [e["kind"] for e in last] == ["trial_aborted", "session_stopped"]
    assert last[0]["reason"] == last[1]["reason"] == "Ctrl-C"
    assert "rig run --resume" in last[1]["resume"]


def test_the_release_button_is_a_real_button(tmp_path):
    prepared = quick_run(tmp_path, "pick", n=1, seed=8, text=_long_pull())
    runner, rig = prepared.runner, prepared.rig

    async def scenario(app, pilot):
        await until(lambda: runner.phase == "pulling")
        await pilot.click("#release")
        await until(lambda: not rig.magnet.engaged)
        press(app, "ctrl+c")

    drive(prepared, scenario)
    events = _events(prepared.session.trial_files()[0])
    fired = [e for e in events if e["kind"] == "release_fired"]
    assert [e["source"] for e in fired] == ["console"]


def _long_pull() -> str:
    from tests.quickrig import QUICK_TEXT

    return QUICK_TEXT.replace("dx_mm = -40.0", "dx_mm = -180.0").replace(
        "[24.0, 25.0]", "[15.0, 16.0]"
    )


def test_release_is_refused_in_a_protocol_without_one(tmp_path):
    prepared = quick_run(tmp_path, "slip", n=1, seed=2)
    runner = prepared.runner

    async def scenario(app, pilot):
        await until(lambda: runner.phase == "pulling")
        press(app, "space")
        await until(lambda: "release refused" in app.message)
        assert "slip protocol has no release" in app.message

    drive(prepared, scenario)
    events = _events(prepared.session.trial_files()[0])
    assert [e["kind"] for e in events].count("release_refused") == 1
    assert "release_fired" not in [e["kind"] for e in events]


@pytest.mark.parametrize(
    ("headless", "tty", "ci", "console"),
    [
        (False, True, "", True),
        (True, True, "", False),
        (False, False, "", False),
        (False, True, "true", False),
        (False, True, "0", True),
    ],
)
def test_the_console_opens_only_in_a_terminal_outside_ci(monkeypatch, headless, tty, ci, console):
    class Args:
        pass

    args = Args()
    args.headless = headless
    monkeypatch.setattr("sys.stdin.isatty", lambda: tty, raising=False)
    monkeypatch.setattr("sys.stdout.isatty", lambda: tty, raising=False)
    monkeypatch.setenv("CI", ci)
    assert console_wanted(args) is console


def test_headless_runs_that_need_a_person_are_refused_on_the_real_rig(tmp_path):
    from pathlib import Path

    from rig.config import read_rig

    lab = read_rig(Path(__file__).parents[2] / "rigs" / "lab.toml")  # built, never connected
    for protocol in ("pick", "slip"):
        with pytest.raises(ConfigError, match="needs a person at the real rig") as caught:
            start_session(protocol, 1, rig=lab, seed=1, out=tmp_path / "out")
        assert "operator console" in str(caught.value)
    assert not (tmp_path / "out").exists()
    prepared = start_session("pick", 1, rig=lab, seed=1, out=tmp_path / "out", console=True)
    assert prepared.runner.interactive and (tmp_path / "out").exists()
    prepared.close()


def test_at_80_by_24_every_trace_and_label_is_on_screen(tmp_path):
    """The smallest terminal a person may have: five traces, readable labels and keys."""
    prepared = quick_run(tmp_path, "pick", n=1, seed=3)
    seen = {}

    async def scenario(app, pilot):
        await until(lambda: app.traces.snapshot()["tension"])  # the traces have values
        await pilot.pause()
        screen = app.screen.region
        for name, (label, _unit) in TRACES.items():
            plot, text = app.query_one(f"#plot-{name}"), app.query_one(f"#label-{name}")
            seen[name] = (
                screen.contains_region(plot.region),
                plot.region.height,
                plot.region.width,
            )
            seen[f"label-{name}"] = text.region.width >= len(label) and screen.contains_region(
                text.region
            )
        for key, (_label, short) in app.BUTTONS.items():
            button = app.query_one(f"#{key}")
            seen[key] = screen.contains_region(button.region) and button.region.width >= len(short)
            seen[f"{key} label"] = str(button.label)
        app.stop_runner("test over")

    app = OperatorConsole(prepared.runner)

    async def main():
        async with app.run_test(size=(80, 24)) as pilot:
            await scenario(app, pilot)
            await until(lambda: not app._worker.is_alive())

    prepared.rig.connect()
    try:
        asyncio.run(main())
    finally:
        app.stop_runner("test over")
        prepared.rig.close()
        prepared.close()
    for name in TRACES:
        on_screen, height, width = seen[name]
        assert on_screen and height >= 2 and width >= 40, (name, seen[name])
        assert seen[f"label-{name}"], name
    for key, (_label, short) in OperatorConsole.BUTTONS.items():
        assert seen[key] and seen[f"{key} label"] == short, key


def test_the_live_grasp_state_is_a_strip_under_the_traces_and_each_change_is_said(
    tmp_path, monkeypatch
):
    from protocols.console import panels
    from tests.protocols.test_live_grasp import Scripted

    prepared = quick_run(
        tmp_path, "pick-assist", n=1, seed=3, classifier=Scripted("slip", at=150, until=200)
    )
    seen = {}
    # everything the console says: the status line keeps only the latest, and the next
    # grasp state can replace it in the same redraw (a run on a loaded machine missed it)
    said: list[str] = []
    say = OperatorConsole._say

    def say_and_keep(app, text, severity="information"):
        said.append(text)
        say(app, text, severity)

    monkeypatch.setattr(OperatorConsole, "_say", say_and_keep)

    async def scenario(app, pilot):
        strip = app.query_one("#grasp-strip")
        await until(lambda: app.grasp_now is not None)
        await until(lambda: "S" in str(strip.render()))
        seen["strip"] = str(strip.render())
        await until(lambda: any("corrective action: back_off on slip" in t for t in said))
        await until(lambda: app.runner.results)

    app = drive(prepared, scenario)
    assert app.error is None
    assert "slip p=0.90" in seen["strip"]
    assert app.grasp_changes[:3] == [(1, "no_slip"), (1, "slip"), (1, "no_slip")]
    # the strip's cells: oldest on the left, one per stretch, lettered by state
    text = panels.grasp_strip(["no_slip"] * 6 + ["slip"] * 4, 5)
    assert str(text) == "···SS"
    assert str(panels.grasp_strip(["slip"], 3)) == "  S"


def test_the_console_keeps_every_method_of_textuals_app(tmp_path):
    """The console's own state must not shadow Textual's App: it calls those methods itself."""
    from textual.app import App

    prepared = quick_run(tmp_path, "pick", n=1, seed=8)
    try:
        app = OperatorConsole(prepared.runner)
        shadowed = [name for name in vars(app) if callable(getattr(App, name, None))]
    finally:
        prepared.close()
    assert shadowed == []


def test_the_seat_prompt_says_where_to_tie_the_string_in_a_mixed_session(tmp_path):
    prepared = quick_run(tmp_path, "mixed", n=2, seed=5, realtime=False)
    runner, rig = prepared.runner, prepared.rig
    runner.operator = PersonAtConsole(rig.person, confirms_seating=True)
    prompts = {}

    async def scenario(app, pilot):
        for k in (1, 2):
            await until(lambda k=k: app.prompt is not None and app.prompt.trial == k)
            await until(lambda k=k: f"trial {k}" in str(app.query_one("#prompt").render()))
            prompts[k] = str(app.query_one("#prompt").render())
            press(app, "enter")

    app = drive(prepared, scenario)
    assert app.error is None
    words = {"fixed_point": "the fixed point", "magnet": "the release magnet"}
    for trial in prepared.schedule.trials:
        assert f"its string on {words[trial.mount]}" in prompts[trial.index]
    assert {t.mount for t in prepared.schedule.trials} == {"fixed_point", "magnet"}
