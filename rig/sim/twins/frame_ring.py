"""Memory the session's process shares with the render process, where finished frames lie.

The render process used to send each frame's JPEG back over its socket. A frame is
100–300 kB, more than a socket buffer holds ahead, so the world's thread read it in
several system calls while the render process was woken to write the rest; each call
let go of the GIL, and on two busy cores each cost about 0.2 ms, 0.4 ms a frame in all.
Now the render process writes every frame into a slot of this ring, and the world's
thread copies it out without a system call: the socket carries only the small messages
that ask for frames, and, when a frame is not finished yet, the wait for it.

A slot is `job id | length | status | bytes`; the job id is written last, so a slot
whose id is the job's holds the whole frame. That needs stores seen in program order,
which x86-64 gives (`ORDERED_STORES`); elsewhere every read first waits for the render
process's word that the frame is done (a system call, which orders memory).
"""

import mmap
import os
import platform
import struct
import tempfile
from pathlib import Path

SLOTS = 64  # a camera has at most 9 frames in flight: room for seven cameras at once
SLOT_BYTES = 4 << 20  # a 1080p JPEG is well under 1 MB; the pages are only used as written
_REST = struct.Struct("<qq")  # length, status
HEADER = 24  # job id, length, status: 8 bytes each
OK, FAILED = 0, 1
ORDERED_STORES = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686")


def _words(map_: mmap.mmap) -> memoryview:
    """The map as 8-byte integers. Fields the other process reads while this one writes
    them are stored through this view, in one aligned store each: `struct.pack_into`
    clears its bytes first and then writes them, and a reader in between saw 0."""
    return memoryview(map_).cast("q")


def shared_file(size: int) -> int:
    """A file descriptor of `size` bytes of anonymous memory, to be passed to the child."""
    if hasattr(os, "memfd_create"):  # Linux: memory with no name anywhere
        fd = os.memfd_create("rig-camera-frames", 0)
    else:  # a file that is gone from the directory as soon as it is made
        shm = Path("/dev/shm")
        with tempfile.TemporaryFile(dir=shm if shm.is_dir() else None) as f:
            fd = os.dup(f.fileno())
    os.ftruncate(fd, size)  # sparse: a slot's pages are only used as far as it is written
    return fd


class FrameRing:
    """The slots; the render process writes, the session's process reads.

    The session's process gives each job a free slot and takes it back once the frame
    is read or nobody wants it, so a frame is never written over before it is read,
    however far one camera's thread falls behind another's."""

    SIZE = SLOTS * (HEADER + SLOT_BYTES)

    def __init__(self, fd: int, create: bool) -> None:
        self.slot = HEADER + SLOT_BYTES  # a multiple of 8: every id is an aligned word
        self.map = mmap.mmap(fd, self.SIZE)  # keeps its own copy of the descriptor
        self._ids = _words(self.map)
        if create:
            for k in range(SLOTS):
                self._ids[k * self.slot // 8] = -1  # no job 0 before it is made

    def write(self, slot: int, job: int, data: bytes, status: int = OK) -> None:
        if len(data) > SLOT_BYTES:
            data = (
                f"a frame of {len(data)} bytes does not fit the render process's "
                f"{SLOT_BYTES >> 20} MiB slots; make the camera smaller"
            ).encode()
            status = FAILED
        at = slot * self.slot
        self.map[at + HEADER : at + HEADER + len(data)] = data
        _REST.pack_into(self.map, at + 8, len(data), status)
        self._ids[at // 8] = job  # last: the slot is whole once its id is the job's

    def read(self, slot: int, job: int) -> tuple[bytes, int] | None:
        """(bytes, status) of `job`, or None while its slot holds another job."""
        at = slot * self.slot
        if self._ids[at // 8] != job:
            return None
        length, status = _REST.unpack_from(self.map, at + 8)
        return bytes(self.map[at + HEADER : at + HEADER + length]), status

    def close(self) -> None:
        self._ids.release()
        self.map.close()


class MessageRing:
    """Small messages from the session's process to the render process, in order.

    One writer and one reader, each moving its own position forwards (the map's first
    two words). A message is a word with its length and its bytes, padded to a whole
    word; one that would run past the end starts again at the beginning, and a length
    of -1 says so. The writer publishes a message by moving its position after the
    bytes are in place (`ORDERED_STORES`).
    """

    SIZE = 1 << 20
    _POSITIONS = 16  # the writer's position, then the reader's

    def __init__(self, fd: int) -> None:
        self.map = mmap.mmap(fd, self._POSITIONS + self.SIZE)
        self._words = _words(self.map)
        self.data = self._POSITIONS

    @staticmethod
    def _span(length: int) -> int:
        return 8 + -(-length // 8) * 8

    def room(self, length: int) -> bool:
        """Whether a message of `length` bytes fits now."""
        w = self._words
        return w[0] - w[1] + 2 * self._span(length) <= self.SIZE

    def put(self, payload: bytes) -> None:
        """Write one message; the caller has made sure there is `room` for it."""
        if self._span(len(payload)) > self.SIZE // 4:
            raise ValueError(f"a message of {len(payload)} bytes is too long for the ring")
        w = self._words
        written = w[0]
        at = written % self.SIZE
        if at + self._span(len(payload)) > self.SIZE:  # no room before the end: start again
            w[(self.data + at) // 8] = -1
            written += self.SIZE - at
            at = 0
        w[(self.data + at) // 8] = len(payload)
        self.map[self.data + at + 8 : self.data + at + 8 + len(payload)] = payload
        w[0] = written + self._span(len(payload))  # last: now it is there

    def get(self) -> bytes | None:
        """The next message, or None if there is none yet."""
        w = self._words
        read = w[1]
        if read == w[0]:
            return None
        at = read % self.SIZE
        length = w[(self.data + at) // 8]
        if length < 0:
            read += self.SIZE - at
            at = 0
            length = w[self.data // 8]
        payload = bytes(self.map[self.data + at + 8 : self.data + at + 8 + length])
        w[1] = read + self._span(length)
        return payload

    def close(self) -> None:
        self._words.release()
        self.map.close()
