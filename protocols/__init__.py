"""Protocols as plans, the trial runner that executes them, and the session API.

A protocol is a `TrialSpec` whose `plan` runs one trial over a `TrialContext`; the
`TrialRunner` executes it for every trial of a session. Start, resume and recover
sessions with `start_session`, `resume_session` and `recover_session`.
"""

from typing import TYPE_CHECKING

from rig.lazy import lazy_exports

__getattr__, __all__ = lazy_exports(
    "protocols",
    {
        "context": (
            "StopRequested",
            "TrialContext",
        ),
        "operator": (
            "Operator",
            "PersonAtConsole",
            "SimulatedOperator",
            "Unattended",
        ),
        "registry": (
            "RegisteredProtocol",
            "Registry",
            "get_protocol",
            "load_registry",
        ),
        "results": (
            "RunFault",
            "RunStopped",
            "TrialResult",
        ),
        "runner": ("TrialRunner",),
        "schedule": (
            "Schedule",
            "ScheduledTrial",
            "build_schedule",
            "seed_streams",
        ),
        "sessions": (
            "NeedsPersonError",
            "SessionRun",
            "plan_session",
            "recover_session",
            "resume_session",
            "start_session",
        ),
        "spec": (
            "Mount",
            "Plan",
            "TrialSpec",
        ),
        "study": (
            "Study",
            "run_study",
        ),
    },
)

if TYPE_CHECKING:  # what type checkers see; at run time each is imported on first use
    from protocols.context import StopRequested, TrialContext
    from protocols.operator import Operator, PersonAtConsole, SimulatedOperator, Unattended
    from protocols.registry import RegisteredProtocol, Registry, get_protocol, load_registry
    from protocols.results import RunFault, RunStopped, TrialResult
    from protocols.runner import TrialRunner
    from protocols.schedule import Schedule, ScheduledTrial, build_schedule, seed_streams
    from protocols.sessions import (
        NeedsPersonError,
        SessionRun,
        plan_session,
        recover_session,
        resume_session,
        start_session,
    )
    from protocols.spec import Mount, Plan, TrialSpec
    from protocols.study import Study, run_study
