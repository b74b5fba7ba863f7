"""Protocols, their trial schedules, the trial runner and the headless progress view."""

from protocols.runner import RunStopped, TrialResult, TrialRunner
from protocols.schedule import Schedule, ScheduledTrial, build_schedule, seed_streams
from protocols.spec import PROTOCOLS, TrialSpec, get_protocol

__all__ = [
    "PROTOCOLS",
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
