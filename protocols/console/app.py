"""The operator console: what the rig is doing, and the release button.

A Textual app on the main thread. It starts the runner in a worker thread and talks to
it only through the runner's thread-safe commands; the runner's observer updates land on
a queue that a 20 Hz timer drains, in the same pass that redraws the live traces.
"""

import queue
import shutil
import threading
import time
from collections import Counter, deque

from rich.markup import escape
from textual import events
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.notifications import SeverityLevel
from textual.widgets import Button, Header, Input, Static
from textual.widgets.button import ButtonVariant

from protocols.console import panels
from protocols.console.live import TRACES, LiveTraces
from protocols.console.plot import TracePlot
from protocols.live import Decision
from protocols.spec import MOUNT_WORDS
from protocols.updates import (
    EventHappened,
    GraspStateChanged,
    Notice,
    PhaseChanged,
    Prompt,
    Question,
    SessionFinished,
    SessionStopped,
    TrialFinished,
    TrialStarted,
    Update,
)

REDRAW_HZ = 20
PANEL_HZ = 4
NOTES = {"1": "slip seen", "2": "tomato damaged"}  # quick notes: type the digit, Enter
STOP_REASON = "operator pressed stop"
COLOURS = {
    "tension": "bold yellow",
    "loadcell": "bold magenta",
    "ir": "bold red",
    "tactile": "bold green",
    "imu": "bold cyan",
}


class _Button(Button, can_focus=False):
    """A button that never takes focus: space and Enter stay the console's own keys."""


class NoteBar(Horizontal):
    """A one-line text entry under the buttons; Esc closes it."""

    BINDINGS = [Binding("escape", "close", "cancel")]

    def __init__(self, placeholder: str, id: str) -> None:
        super().__init__(id=id, classes="notebar")
        self._placeholder = placeholder

    def compose(self) -> ComposeResult:
        yield Input(placeholder=self._placeholder, id=f"{self.id}-input")

    def open(self) -> None:
        self.display = True
        self.query_one(Input).focus()

    def action_close(self) -> None:
        self.query_one(Input).value = ""
        self.display = False
        self.app.set_focus(None)


class OperatorConsole(App):
    """Trial, phase, parameters, live traces, stream rates, outcomes, disk, keys."""

    TITLE = "rig operator console"
    AUTO_FOCUS = None  # a focused text entry would swallow space and the letter keys
    CSS = """
    #top { height: 9; }
    .panel { width: 1fr; height: 100%; border: round $primary; padding: 0 1; }
    .trace { height: 3; }
    .trace-label { width: 22; }
    #grasp { height: 1; }
    #prompt { height: 4; border: round $secondary; padding: 0 1; }
    #prompt.alert { border: heavy $error; }
    #buttons { height: 3; }
    #release { width: 2fr; }
    #stop { width: 1fr; }
    .notebar { height: 3; display: none; }
    #keys { height: 2; color: $text-muted; }
    /* a small terminal (80x24): no borders, two rows a trace, one-line buttons */
    Screen.-compact #top { height: 7; }
    Screen.-compact .panel { border: none; padding: 0 1 0 0; }
    Screen.-compact #trial { width: 3fr; }
    Screen.-compact #streams { width: 3fr; }
    Screen.-compact #session { width: 2fr; }
    Screen.-compact .trace { height: 2; }
    Screen.-compact .trace-label { width: 17; }
    Screen.-compact #prompt { height: 2; border: none; padding: 0; }
    Screen.-compact #prompt.alert { border: none; background: $error 40%; }
    Screen.-compact #buttons { height: 1; }
    Screen.-compact #buttons Button { height: 1; border: none; min-width: 0; width: 1fr; }
    Screen.-compact #keys { display: none; }
    """
    # the full layout needs this many rows and columns; below either it goes compact
    FULL_SIZE = (120, 34)
    BUTTONS = {  # id: (label, label when compact)
        "release": ("RELEASE  (space / r)", "RELEASE space"),
        "stop": ("STOP  (s / Esc)", "STOP s/Esc"),
        "pause": ("pause (p)", "pause p"),
        "mark": ("mark (m)", "mark m"),
        "tomato": ("new tomato (t)", "tomato t"),
    }
    BINDINGS = [
        Binding("space", "release", "RELEASE"),
        Binding("r", "release", "release", show=False),
        Binding("s", "stop", "STOP"),
        Binding("escape", "stop", "stop", show=False),
        Binding("p", "pause", "pause/go on"),
        Binding("m", "mark", "mark"),
        Binding("t", "tomato", "new tomato"),
        Binding("enter", "confirm", "seated"),
        Binding("a", "answer('rerun')", "re-run"),
        Binding("g", "answer('next')", "go on"),
        Binding("e", "answer('end')", "end"),
        Binding("ctrl+c", "interrupt", "stop & quit", priority=True),
        Binding("ctrl+q", "quit_run", "quit", priority=True, show=False),
    ]

    def __init__(self, runner, traces: LiveTraces | None = None) -> None:
        super().__init__()
        self.runner = runner
        self.rig = runner.rig
        board_rate = self.rig.board.rate_hz
        self.traces = traces or LiveTraces(rate_hz=board_rate)
        self.updates: queue.SimpleQueue = queue.SimpleQueue()
        runner.observers.append(self.updates.put)
        self.nominal = {s.topic: s.rate_hz for s in self.rig.streams}
        self.results = None
        self.error: BaseException | None = None
        self.phase = "starting"
        self.trial: TrialStarted | None = None
        self.question: Question | None = None
        self.prompt: Prompt | None = None
        self.outcomes: Counter[str] = Counter()
        self.qa_fail = 0
        self.done = len(runner.schedule.trials) - len(runner.trials)
        self.message = ""
        self.redraws = 0
        self.release_latencies_ms: list[float] = []  # request -> magnet command, runner side
        self._redraw_times: deque[float] = deque(maxlen=4 * REDRAW_HZ)
        self._free: int | None = None
        self._free_at = 0.0
        self._panels_at = 0.0
        self._dropped: dict[str, int] = {}
        self._pause_wanted = False
        self._quitting = False
        self._detach_traces = None
        self._prompt_text: str | None = None
        self._leaving = False
        # the live grasp state (`rig run --classifier`): the last seconds of decisions
        self.grasp_states: deque[str] = deque(maxlen=int(5 * board_rate))
        self.grasp_now: Decision | None = None
        self.grasp_changes: list[tuple[int, str]] = []  # (trial, new state)
        self._worker = threading.Thread(target=self._work, name="trial runner", daemon=True)

    # --- layout and lifecycle --------------------------------------------------------

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="top"):
            yield Static(id="trial", classes="panel")
            yield Static(id="streams", classes="panel")
            yield Static(id="session", classes="panel")
        with Vertical(id="traces"):
            for name in TRACES:
                with Horizontal(classes="trace"):
                    yield Static(id=f"label-{name}", classes="trace-label")
                    yield TracePlot(COLOURS[name], id=f"plot-{name}")
            if self.runner.live is not None:
                with Horizontal(classes="trace", id="grasp"):
                    yield Static("grasp state", classes="trace-label")
                    yield Static(id="grasp-strip")
        yield Static(id="prompt")
        with Horizontal(id="buttons"):
            variants: dict[str, ButtonVariant] = {"release": "error", "stop": "warning"}
            for key, (label, _short) in self.BUTTONS.items():
                yield _Button(label, id=key, variant=variants.get(key, "default"))
        yield NoteBar(
            "note: 1 = slip seen, 2 = tomato damaged, or type it; Enter saves, Esc cancels",
            id="markbar",
        )
        yield NoteBar(
            "tomato id, e.g. T07; Enter declares it from the next trial on, Esc cancels",
            id="tomatobar",
        )
        # the keys as one fixed line: Textual's Footer rebuilds itself on every focus change,
        # a layout pass that could delay a release press by a tenth of a second
        yield Static(panels.KEYS, id="keys")

    def on_mount(self) -> None:
        self.sub_title = f"{self.runner.spec.name}  {self.runner.session.path}"
        self._plots = {n: self.query_one(f"#plot-{n}", TracePlot) for n in TRACES}
        self._labels = {n: self.query_one(f"#label-{n}", Static) for n in TRACES}
        self._panels = {n: self.query_one(f"#{n}", Static) for n in ("trial", "streams", "session")}
        self._prompt_box = self.query_one("#prompt", Static)
        self._strip = (
            self.query_one("#grasp-strip", Static) if self.runner.live is not None else None
        )
        self._detach_traces = self.traces.attach(self.rig.streams)
        self.set_interval(1 / REDRAW_HZ, self._redraw)
        self._fit(self.size)
        self._worker.start()
        self._redraw()

    def on_unmount(self) -> None:
        self.stop_runner("the console closed")

    def stop_runner(self, reason: str, timeout_s: float = 30.0) -> None:
        """Make sure the runner has ended (stopping it safely if need be) and detach."""
        if self._worker.is_alive():  # closed before the run ended: never leave it running
            self.runner.request_stop(reason)
            self._worker.join(timeout=timeout_s)
        if self._detach_traces is not None:
            self._detach_traces()
            self._detach_traces = None

    def _work(self) -> None:
        try:
            self.results = self.runner.run()
        except BaseException as e:  # handed to whoever started the console, never swallowed
            self.error = e

    @property
    def redraw_hz(self) -> float:
        t = self._redraw_times
        return (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 and t[-1] > t[0] else 0.0

    # --- the timer: updates from the runner, then the redraw -------------------------

    def _redraw(self) -> None:
        if self._leaving:  # the screen may already be torn down
            return
        changed = False
        while True:
            try:
                update = self.updates.get_nowait()
            except queue.Empty:
                break
            self._handle(update)
            changed = True
        now = time.monotonic()
        self._redraw_times.append(now)
        self.redraws += 1
        snapshot = self.traces.snapshot()
        for name in TRACES:
            self._plots[name].show(snapshot[name])
        if self._strip is not None:
            self._strip.update(
                panels.grasp_strip(
                    list(self.grasp_states),
                    max(10, self._strip.size.width - 40),
                    self.grasp_now,
                    self.runner.live.classifier.name,
                ),
                layout=False,
            )
        # numbers and tables change slowly and cost more to draw than the traces: a few
        # times a second, or at once when the runner said something
        if changed or now - self._panels_at >= 1 / PANEL_HZ:
            self._panels_at = now
            for name, (label, unit) in TRACES.items():
                # fixed-size widgets: skipping the layout pass keeps a redraw to a few ms
                text = panels.trace_label(name, label, unit, snapshot[name])
                self._labels[name].update(text, layout=False)
            self._draw_panels(now)
        if not self._worker.is_alive() and self.updates.empty():
            self._leave()

    def _draw_panels(self, now: float) -> None:
        if now - self._free_at >= 1.0:
            self._free_at = now
            try:
                self._free = shutil.disk_usage(self.runner.session.path).free
            except OSError:
                self._free = None
        dropped = self.runner.live_dropped() or self._dropped
        total = len(self.runner.schedule.trials)
        self._panels["trial"].update(
            panels.trial_panel(self.trial, self.phase, total, self.done), layout=False
        )
        rates = self.traces.rates(self.rig.clock.now_ns())
        self._panels["streams"].update(
            panels.streams_table(rates, self.nominal, dropped), layout=False
        )
        self._panels["session"].update(
            panels.session_panel(
                self.outcomes, self.qa_fail, self._free, self.redraw_hz, self.message
            ),
            layout=False,
        )
        self._show_prompt()

    def _handle(self, update: Update) -> None:
        match update:
            case PhaseChanged(phase=phase):
                if self.phase == "paused" and phase != "paused":
                    self._pause_wanted = False
                self.phase = phase
                if phase not in ("stopped", "qa_review"):
                    self.question = None
                if phase != "seating":
                    self.prompt = None
            case TrialStarted():
                self.trial, self.prompt = update, None
                self.grasp_states.clear()
                self.grasp_now = None
            case EventHappened():
                self._on_event(update)
            case GraspStateChanged(trial=trial, decision=d, changed=changed):
                self.grasp_states.append(d.state)
                self.grasp_now = d
                if changed:
                    self.grasp_changes.append((trial, d.state))
                    self.message = f"grasp state: {d.state} (p={d.probability:.2f})"
            case Notice(text=text, level=level):
                self._say(text, level)
            case Prompt():
                self.prompt = update
            case Question():
                self.question = update
            case TrialFinished(result=r):
                self.outcomes[r.result] += 1
                self.qa_fail += r.qa == "fail"
                self.done += r.good
                if r.stats is not None:
                    self._dropped = r.stats.dropped
                qa = f", QA {r.qa}" + (f" ({r.qa_reason})" if r.qa_reason else "") if r.qa else ""
                self._say(
                    f"trial {r.index}: {r.result}{qa}", "warning" if not r.good else "information"
                )
            case SessionStopped(reason=reason):
                self._say(f"session stopped: {reason}", "error")
            case SessionFinished():
                self._say("session finished")

    def _on_event(self, u: EventHappened) -> None:
        detail = u.detail
        match u.kind:
            case "release_fired":
                if u.latency_ms is not None:
                    self.release_latencies_ms.append(u.latency_ms)
                    latency = f" ({u.latency_ms:.1f} ms after the request)"
                else:
                    latency = ""
                self._say(f"RELEASE fired by {u.source}{latency}")
            case "release_refused":
                self._say(f"release refused: {detail['reason']}", "warning")
            case "mark":
                where = "on /events" if u.recorded else "in the journal (no trial recording)"
                self._say(f"note {where}: {detail['note']}")
            case "corrective_action":
                self._say(
                    f"corrective action: {detail['action']} on {detail['state']} "
                    f"({detail['latency_ms']} ms after the sample)",
                    "warning",
                )
            case "trial_aborted":
                self._say(f"trial {u.trial} aborted: {detail['reason']}", "error")

    def _say(self, text: str, severity: SeverityLevel = "information") -> None:
        self.message = text
        if severity != "information":  # a toast costs a layout pass: only for what matters
            self.notify(text, severity=severity, timeout=4, markup=False)

    def _show_prompt(self) -> None:
        box = self._prompt_box
        alert = True
        if self.question is not None:
            k = self.question.trial
            text = (
                f"[b]trial {k}: {escape(self.question.reason)}[/]\n"
                f"[b]a[/] re-run trial {k} (a new file)   [b]g[/] go on with the next trial   "
                "[b]e[/] end the session (resume it later with rig run --resume)"
            )
        elif self.prompt is not None and self.prompt.kind == "teach":
            text = (
                f"[b]Trial {self.prompt.trial}: bring the open gripper to a fruit on the "
                "plant[/] (the arm is in free-drive: move it by hand), then press [b]Enter[/]"
            )
        elif self.prompt is not None:
            tomato = escape(self.prompt.specimen_id) or "none declared (t)"
            where = MOUNT_WORDS.get(self.prompt.mount)
            tie = f"its string on [b]{where}[/], " if where else ""
            text = (
                f"[b]Seat the tomato for trial {self.prompt.trial}[/] between the open "
                f"fingers, {tie}then press [b]Enter[/].   tomato: {tomato}"
            )
        elif self.phase == "paused":
            text = "[b]paused[/] after the trial: [b]p[/] goes on, [b]t[/] declares a new tomato"
        elif self._pause_wanted:
            text = "pausing after this trial ([b]p[/] cancels)"
        else:
            alert = False
            text = escape(self.message)
        if box.has_class("alert") != alert:
            box.set_class(alert, "alert")
        if text != self._prompt_text:
            self._prompt_text = text
            box.update(text, layout=False)

    # --- what the operator does ------------------------------------------------------

    def check_action(self, action: str, parameters: tuple) -> bool | None:
        if action == "answer":
            return True if self.question is not None else None
        if action == "confirm":
            return True if self.prompt is not None else None
        return True

    def action_release(self) -> None:
        self.runner.request_release("console")

    def action_stop(self) -> None:
        if self.question is not None:
            self._say("already stopped: a re-runs, g goes on, e ends the session", "warning")
            return
        self.runner.request_stop(STOP_REASON, ask=True)
        self._say("STOP: the arm stops, valve and magnet go to their safe states", "warning")

    def action_pause(self) -> None:
        self._pause_wanted = not self._pause_wanted
        if self._pause_wanted:
            self.runner.request_pause()
        else:
            self.runner.request_resume()

    def action_mark(self) -> None:
        self.query_one("#markbar", NoteBar).open()

    def action_tomato(self) -> None:
        self.query_one("#tomatobar", NoteBar).open()

    def action_confirm(self) -> None:
        if self.prompt is not None:
            self.runner.confirm_seated()
            self.prompt = None

    def action_answer(self, choice: str) -> None:
        if self.question is not None:
            self.runner.answer(choice)
            self.question = None

    def action_interrupt(self) -> None:
        self._stop_and_quit("Ctrl-C")

    def action_quit_run(self) -> None:
        self._stop_and_quit("the operator quit the console")

    def _stop_and_quit(self, reason: str) -> None:
        if self._quitting or not self._worker.is_alive():
            self._leave()
            return
        self._quitting = True
        self.runner.request_stop(reason)
        self._say(f"{reason}: stopping safely, then quitting", "warning")

    def on_resize(self, event: events.Resize) -> None:
        self._fit(event.size)

    def _fit(self, size) -> None:
        """The compact layout below FULL_SIZE: every trace and label stays on screen."""
        width, height = size
        compact = width < self.FULL_SIZE[0] or height < self.FULL_SIZE[1]
        if self.screen.has_class("-compact") != compact:
            self.screen.set_class(compact, "-compact")
            for key, (label, short) in self.BUTTONS.items():
                self.query_one(f"#{key}", Button).label = short if compact else label

    def _leave(self) -> None:
        self._leaving = True
        self.exit()

    def on_button_pressed(self, event: Button.Pressed) -> None:
        actions = {
            "release": self.action_release,
            "stop": self.action_stop,
            "pause": self.action_pause,
            "mark": self.action_mark,
            "tomato": self.action_tomato,
        }
        if event.button.id is not None:  # every button of ours has an id
            actions[event.button.id]()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        value = event.value.strip()
        bar = event.input.parent
        if not isinstance(bar, NoteBar):  # the console's only inputs sit in its note bars
            return
        if bar.id == "markbar" and value:
            self.runner.mark(NOTES.get(value, value))
        elif bar.id == "tomatobar" and value:
            self.runner.declare_specimen(value)
        bar.action_close()
