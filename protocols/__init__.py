"""Protocols, their trial schedules, the trial runner, the headless view and the console."""

from protocols.results import RunFault, RunStopped, TrialResult
from protocols.runner import TrialRunner
from protocols.schedule import Schedule, ScheduledTrial, build_schedule, seed_streams
from protocols.spec import PROTOCOLS, TrialSpec, get_protocol

__all__ = [
    "PROTOCOLS",
    "RunFault",
    "RunStopped",
    "Schedule",
    "ScheduledTrial",
    "TrialResult",
    "TrialRunner",
    "TrialSpec",
    "build_schedule",
    "get_protocol",
    "seed_streams",
]
