"""The quality gate at the end of each trial: rates, sequence gaps, drops, camera fps."""

from dataclasses import dataclass

from protocols.outcome import TrialTally
from rig.config import QaConfig
from rig.samples import CameraFrame


@dataclass(frozen=True)
class QaVerdict:
    passed: bool
    reasons: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        return "pass" if self.passed else "fail"

    @property
    def reason(self) -> str:
        return "; ".join(self.reasons)


def quality_gate(streams, tally: TrialTally, dropped: dict[str, int], qa: QaConfig) -> QaVerdict:
    """Judge one finished trial against the rig file's `[qa]` thresholds.

    `streams` are the rig's streams (each declares its topic and nominal `rate_hz`),
    `dropped` the recorder's drop counts per topic.
    """
    reasons = []
    for stream in streams:
        nominal = stream.rate_hz
        topic = stream.topic
        camera = stream.message_type is CameraFrame
        need = (qa.min_camera_fps_fraction if camera else qa.min_rate_fraction) * nominal
        achieved = tally.rate_hz(topic)
        if achieved is None:
            reasons.append(f"{topic}: fewer than 2 messages")
        elif achieved < need:
            what = "camera at" if camera else "at"
            unit = "fps" if camera else "Hz"
            reasons.append(
                f"{topic} {what} {achieved:.1f} {unit}, below {need:.1f} ({nominal:g} nominal)"
            )
    if tally.sequence_gaps > qa.max_sequence_gaps:
        reasons.append(
            f"{tally.sequence_gaps} sensor-board sequence gaps (at most {qa.max_sequence_gaps})"
        )
    total_dropped = sum(dropped.values())
    if total_dropped > qa.max_dropped:
        worst = ", ".join(f"{t} {n}" for t, n in sorted(dropped.items()) if n)
        reasons.append(f"{total_dropped} messages dropped ({worst}; at most {qa.max_dropped})")
    return QaVerdict(not reasons, tuple(reasons))
