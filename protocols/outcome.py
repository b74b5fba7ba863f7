"""What a trial's streams add up to: message counts, timing, sequence gaps, the true outcome."""

from collections import Counter

from rig.samples import BoardReading, SimTruth


class TrialTally:
    """Subscribes to every stream of a trial and keeps what the summary and the QA need.

    It runs on the devices' threads, so each sample costs a few dictionary updates only.
    """

    def __init__(self) -> None:
        self.messages: Counter[str] = Counter()
        self.first_ns: dict[str, int] = {}
        self.last_ns: dict[str, int] = {}
        self.last_seen_ns: dict[str, int] = {}  # receive time: what the stall watchdog reads
        self.sequence_gaps = 0
        self._last_seq: int | None = None
        self.truth_states: list[str] = []  # distinct states in the order they first appeared
        self.final_truth: str | None = None
        self.slip_samples = 0

    def __call__(self, sample) -> None:
        topic = sample.topic
        self.messages[topic] += 1
        self.first_ns.setdefault(topic, sample.log_time_ns)
        self.last_ns[topic] = sample.log_time_ns
        self.last_seen_ns[topic] = sample.publish_time_ns
        payload = sample.payload
        if isinstance(payload, BoardReading):
            if self._last_seq is not None and payload.seq != (self._last_seq + 1) & 0xFFFF:
                self.sequence_gaps += 1
            self._last_seq = payload.seq
        elif isinstance(payload, SimTruth):
            if not self.truth_states or self.truth_states[-1] != payload.state:
                self.truth_states.append(payload.state)
            self.final_truth = payload.state
            self.slip_samples += payload.state == "slip"

    @property
    def slipped(self) -> bool:
        return self.slip_samples > 0

    def rate_hz(self, topic: str) -> float | None:
        """Achieved rate of `topic` over the trial, on the session clock."""
        n = self.messages.get(topic, 0)
        if n < 2 or self.last_ns[topic] <= self.first_ns[topic]:
            return None
        return (n - 1) / ((self.last_ns[topic] - self.first_ns[topic]) / 1e9)

    def result(self) -> str:
        """The true outcome where the simulator tells it; `unlabelled` on the real rig."""
        if self.final_truth is None:
            return "unlabelled"
        if self.final_truth == "slip":  # still sliding when the recording stopped
            return "no_slip"
        return self.final_truth
