"""Recording: channels, the MCAP trial recorder, session folders, journal, reader, recovery."""

from acquisition.channels import ChannelSpec, channel_for_stream, events_channel
from acquisition.journal import Journal
from acquisition.reader import TrialFile, open_trial
from acquisition.recorder import RecorderStats, TrialRecorder
from acquisition.recovery import recover_partial
from acquisition.session import Session, create_session, open_session

__all__ = [
    "ChannelSpec",
    "Journal",
    "RecorderStats",
    "Session",
    "TrialFile",
    "TrialRecorder",
    "channel_for_stream",
    "create_session",
    "events_channel",
    "open_session",
    "open_trial",
    "recover_partial",
]
