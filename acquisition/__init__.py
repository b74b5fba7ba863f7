"""Recording: channels, the MCAP trial recorder, session folders, journal, reader, recovery."""

from typing import TYPE_CHECKING

from rig.lazy import lazy_exports

__getattr__, __all__ = lazy_exports(
    "acquisition",
    {
        "channels": (
            "ChannelSpec",
            "channel_for_stream",
            "events_channel",
        ),
        "journal": ("Journal",),
        "reader": (
            "TrialFile",
            "open_trial",
        ),
        "record": (
            "PlannedTrial",
            "ProtocolOrigin",
            "SessionRecord",
        ),
        "recorder": (
            "RecorderStats",
            "TrialRecorder",
        ),
        "recovery": ("recover_partial",),
        "session": (
            "Session",
            "create_session",
            "open_session",
        ),
    },
)

if TYPE_CHECKING:  # what type checkers see; at run time each is imported on first use
    from acquisition.channels import ChannelSpec, channel_for_stream, events_channel
    from acquisition.journal import Journal
    from acquisition.reader import TrialFile, open_trial
    from acquisition.record import PlannedTrial, ProtocolOrigin, SessionRecord
    from acquisition.recorder import RecorderStats, TrialRecorder
    from acquisition.recovery import recover_partial
    from acquisition.session import Session, create_session, open_session
