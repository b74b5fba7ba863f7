"""One trial's MCAP file, written by one thread from bounded per-topic queues.

Devices call `put()` from their own threads; only the writer thread touches the mcap
`Writer` (it has no lock). The file is written as `trial-NNNN.mcap.partial`, flushed and
fsynced every second and at every phase change so that a crash loses at most a second,
then finished, fsynced and renamed. A phase change waits for the flush, not the fsync.
"""

import hashlib
import os
import queue
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, cast

from mcap.writer import CompressionType, Writer

from acquisition.channels import ChannelSpec
from rig.errors import RecordingError
from rig.samples import Sample

_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}
LIBRARY = "rig-suite/0.1"


@dataclass
class RecorderStats:
    """What a finished recording holds: counts, drops and the file's hash."""

    path: Path
    messages: dict[str, int] = field(default_factory=dict)
    dropped: dict[str, int] = field(default_factory=dict)
    first_ns: dict[str, int] = field(default_factory=dict)
    last_ns: dict[str, int] = field(default_factory=dict)
    sha256: str = ""
    bytes: int = 0


class _HashingFile:
    """A file that hashes what is written to it, on a helper thread.

    Re-reading a finished trial to hash it cost as much as a tenth of the recorder's
    time; hashlib releases the GIL on large buffers, so the hash runs on the other core.
    """

    def __init__(self, f) -> None:
        self._f = f
        self._blocks: queue.SimpleQueue = queue.SimpleQueue()
        self._sha = hashlib.sha256()
        self._thread = threading.Thread(target=self._run, name="recorder sha256", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while (block := self._blocks.get()) is not None:
            self._sha.update(block)

    def write(self, data) -> int:
        self._blocks.put(bytes(data))
        return self._f.write(data)

    def hexdigest(self) -> str:
        self._blocks.put(None)
        self._thread.join()
        return self._sha.hexdigest()

    def __getattr__(self, name):
        return getattr(self._f, name)


class _TopicQueue:
    __slots__ = (
        "spec",
        "channel_id",
        "items",
        "capacity",
        "sequence",
        "dropped",
        "written",
        "first_ns",
        "last_ns",
    )

    def __init__(self, spec: ChannelSpec) -> None:
        self.spec = spec
        self.channel_id = -1
        self.items: deque[Sample] = deque()
        self.capacity = spec.queue_capacity
        self.sequence = 0
        self.dropped = 0
        self.written = 0
        self.first_ns: int | None = None
        self.last_ns: int | None = None


class TrialRecorder:
    """Records one trial; `put()` is thread-safe, everything else is the runner's.

    With `block_when_full` (virtual time: nothing waits on the wall clock) a full queue
    makes the producer wait; otherwise the sample is dropped and counted for its topic.

    Use it as a context manager: `with TrialRecorder(...) as recorder:` starts it, and a
    block that raises before `finish()` aborts the recording — the file is finished with
    an `aborted` outcome that says why, or, if even that fails (a full disk), its
    `.partial` is left for recovery. Either way the writer thread has ended.
    """

    def __init__(
        self,
        path: Path,
        channels: list[ChannelSpec],
        metadata: dict[str, str],
        attachments: dict[str, bytes] | None = None,
        compression: str = "zstd",
        chunk_size: int = 1 << 20,
        fsync_interval_s: float = 1.0,
        block_when_full: bool = False,
    ) -> None:
        if path.suffix != ".mcap":
            raise RecordingError(f"trial files end in .mcap, got {path.name}")
        self.path = path
        self.partial_path = path.with_name(path.name + ".partial")
        if path.exists() or self.partial_path.exists():
            raise RecordingError(f"{path} already exists: recordings are never overwritten")
        self._queues = {c.topic: _TopicQueue(c) for c in channels}
        self._metadata = metadata
        self._attachments = attachments or {}
        self._compression = _COMPRESSION[compression]
        self._chunk_size = chunk_size
        self._fsync_interval = fsync_interval_s
        self._block = block_when_full
        self._cond = threading.Condition()
        self._flush_requested = 0  # generation numbers: requested vs. done
        self._flush_done = 0
        self._closing = False
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        self._file: _HashingFile  # opened by start(), before the writer thread runs

    # --- producer side ---------------------------------------------------------------

    def start(self) -> "TrialRecorder":
        self._file = _HashingFile(open(self.partial_path, "xb"))  # noqa: SIM115 - writer closes it
        self._thread = threading.Thread(
            target=self._run, name=f"recorder {self.path.name}", daemon=True
        )
        self._thread.start()
        return self

    def __enter__(self) -> "TrialRecorder":
        return self.start()

    def __exit__(self, exc_type: object, exc: BaseException | None, tb: object) -> None:
        if exc is not None and self._thread is not None and not self._closing:
            self.abort(f"{type(exc).__name__}: {exc}")

    def abort(self, reason: str) -> RecorderStats | None:
        """Finish the file as an aborted trial; None, the `.partial` kept, if that fails."""
        try:
            return self.finish({"status": "aborted", "reason": reason})
        except RecordingError:
            return None

    def put(self, sample: Sample) -> None:
        """Queue a sample for writing; samples on unknown topics are a programming error."""
        q = self._queues.get(sample.topic)
        if q is None:
            raise RecordingError(f"no channel registered for {sample.topic}")
        with self._cond:
            self._raise_if_failed()
            if len(q.items) >= q.capacity:
                if not self._block:
                    q.dropped += 1
                    return
                while len(q.items) >= q.capacity and self._error is None and not self._closing:
                    self._cond.wait(0.1)
                self._raise_if_failed()
            q.items.append(sample)
            self._cond.notify_all()

    def flush(self, wait: bool = True) -> None:
        """Flush and fsync everything queued so far (a phase change).

        With `wait`, returns once the writer has handed it to the OS: a killed process from
        then on loses nothing before it. The writer fsyncs it straight after, before it
        writes anything newer; the caller does not wait for the disk.
        """
        if self._thread is None:
            raise RecordingError(f"{self.path.name}: flush() needs a started recorder")
        with self._cond:
            self._flush_requested += 1
            generation = self._flush_requested
            self._cond.notify_all()
            while wait and self._flush_done < generation and self._error is None:
                if not self._thread.is_alive():  # the writer is gone: nobody will flush
                    self._error = self._error or RecordingError(
                        f"{self.path.name}: the writer thread stopped before this flush"
                    )
                    break
                self._cond.wait(0.1)
            self._raise_if_failed()

    def finish(self, outcome: dict[str, str]) -> RecorderStats:
        """Drain, write `outcome` metadata and the summary, fsync, rename; return the stats."""
        if self._thread is None or self._closing:
            raise RecordingError(f"{self.path.name}: finish() needs a started, unfinished recorder")
        with self._cond:
            self._outcome = outcome
            self._closing = True
            self._cond.notify_all()
        self._thread.join()
        self._raise_if_failed()
        os.replace(self.partial_path, self.path)
        fsync_dir(self.path.parent)
        return self._stats()

    @property
    def dropped(self) -> dict[str, int]:
        return {t: q.dropped for t, q in self._queues.items()}

    def _raise_if_failed(self) -> None:
        if self._error is not None:
            raise RecordingError(
                f"recording {self.partial_path.name} failed: {self._error}"
            ) from self._error

    # --- the writer thread -----------------------------------------------------------

    def _run(self) -> None:
        try:
            # data CRCs too: then a reader can check every byte of the data section, the
            # message indexes between the chunks included, not only the chunks themselves
            writer = Writer(
                # mcap types its output as IO; _HashingFile forwards every file method to one
                cast(IO[bytes], self._file),
                chunk_size=self._chunk_size,
                compression=self._compression,
                enable_data_crcs=True,
            )
            writer.start(profile="", library=LIBRARY)
            for q in self._queues.values():
                s = q.spec
                schema_id = writer.register_schema(s.schema_name, s.schema_encoding, s.schema_data)
                q.channel_id = writer.register_channel(
                    s.topic, s.message_encoding, schema_id, s.metadata
                )
            writer.add_metadata("trial", self._metadata)
            for name, data in self._attachments.items():
                writer.add_attachment(0, 0, name, "text/plain", data)
            self._sync(writer)
            last_sync = time.monotonic()
            while True:
                with self._cond:
                    while (
                        not self._closing
                        and self._flush_requested == self._flush_done
                        and not any(q.items for q in self._queues.values())
                    ):
                        self._cond.wait(self._fsync_interval)
                        if time.monotonic() - last_sync >= self._fsync_interval:
                            break
                    batches = [(q, list(q.items)) for q in self._queues.values() if q.items]
                    for q, _ in batches:
                        q.items.clear()
                    closing, flush = self._closing, self._flush_requested
                    self._cond.notify_all()
                for q, items in batches:
                    self._write(writer, q, items)
                now = time.monotonic()
                if closing:
                    with self._cond:
                        leftover = any(q.items for q in self._queues.values())
                    if leftover:
                        continue
                    writer.add_metadata("outcome", self._outcome_with_counts())
                    writer.finish()
                    self._file.flush()
                    os.fsync(self._file.fileno())
                    self._bytes = self._file.tell()
                    self._file.close()
                    self._sha256 = self._file.hexdigest()
                    with self._cond:
                        self._flush_done = flush
                        self._cond.notify_all()
                    return
                if flush != self._flush_done or now - last_sync >= self._fsync_interval:
                    # the flush is done once the OS has the bytes: a killed process loses
                    # nothing the OS has. The fsync follows before anything newer is written,
                    # so a power cut loses the same bytes whether the runner waited for it or
                    # not; waiting would only hold the arm, or the simulated world (0.11 s of
                    # fsyncs in five slip trials of full-size frames on this project's machine)
                    writer.flush()
                    with self._cond:
                        self._flush_done = flush
                        self._cond.notify_all()
                    os.fsync(self._file.fileno())
                    last_sync = now
        except BaseException as e:  # stored and re-raised to the runner on its next call
            with self._cond:
                self._error = e
                self._cond.notify_all()
            if self._file is not None and not self._file.closed:
                self._file.close()
                self._file.hexdigest()  # ends the hashing thread

    def _write(self, writer: Writer, q: _TopicQueue, items: list[Sample]) -> None:
        encode, cid = q.spec.encode, q.channel_id
        for sample in items:
            writer.add_message(
                channel_id=cid,
                log_time=sample.log_time_ns,
                publish_time=sample.publish_time_ns,
                sequence=q.sequence & 0xFFFFFFFF,
                data=encode(sample.payload, sample.log_time_ns),
            )
            q.sequence += 1
        q.written += len(items)
        if q.first_ns is None:
            q.first_ns = items[0].log_time_ns
        q.last_ns = items[-1].log_time_ns

    def _sync(self, writer: Writer) -> None:
        writer.flush()
        os.fsync(self._file.fileno())

    def _outcome_with_counts(self) -> dict[str, str]:
        out = dict(self._outcome)
        for topic, q in self._queues.items():
            out[f"messages{topic}"] = str(q.written)
            out[f"dropped{topic}"] = str(q.dropped)
        return out

    def _stats(self) -> RecorderStats:
        return RecorderStats(
            path=self.path,
            messages={t: q.written for t, q in self._queues.items()},
            dropped={t: q.dropped for t, q in self._queues.items()},
            first_ns={t: q.first_ns for t, q in self._queues.items() if q.first_ns is not None},
            last_ns={t: q.last_ns for t, q in self._queues.items() if q.last_ns is not None},
            sha256=self._sha256,
            bytes=self._bytes,
        )


def fsync_dir(path: Path) -> None:
    """Make a rename in `path` durable: a file is not on disk until its folder is synced."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
