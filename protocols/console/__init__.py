"""The operator console (Textual): live traces, the release button, stop, pause, marks."""

from protocols.console.app import OperatorConsole
from protocols.console.live import LiveTraces

__all__ = ["LiveTraces", "OperatorConsole"]
