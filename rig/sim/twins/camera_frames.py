"""The realistic camera's frames: rendered and encoded off the world's thread.

A frame is a pure function of its `Shot`, its seed and the bank frames it draws on
(`camera_real` decides which, on the world's thread), so where it is made changes no
byte. `FrameMaker` makes them. Two places run it:

- `FrameProcess` (the default): one process of its own, shared by every camera of this
  Python process and started once (spawning it and importing numpy and OpenCV takes
  about half a second). The world's thread only posts each frame's shot and copies its
  JPEG out. Rendering holds the GIL for much of its time (numpy on small arrays, the
  segments' Python), so on worker threads it ran beside the world's thread by little:
  15.5× real time on two cores against 21× with no camera work at all.

  Jobs go to the process through a byte ring and finished frames come back in a ring of
  slots, both in shared memory (`frame_ring`): the world's thread makes no system call
  for a frame that is ready, and so never lets go of the GIL to the recorder's threads
  (a frame's 100-300 kB over the socket cost it about 0.5 ms). The socket carries a
  camera's setup, acknowledged so that its jobs cannot overtake it, and the wait for a
  frame not yet done. Where stores are not published in program order (not x86-64)
  everything goes by the socket.
- `FrameThreads`: a pool of threads in this process (`[sim.camera] render_process =
  false`), where a process cannot be started.

Frames come back in the order they were asked for; a bank frame stays where it was
made until the camera forgets it.
"""

import atexit
import contextlib
import dataclasses
import itertools
import os
import pickle
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from multiprocessing.connection import Connection
from pathlib import Path

import cv2
import numpy as np
import simplejpeg

from rig.errors import RigError
from rig.sim.twins.frame_ring import (
    FAILED,
    OK,
    ORDERED_STORES,
    SLOTS,
    FrameRing,
    MessageRing,
    shared_file,
)
from rig.sim.twins.jpeg_segments import SegmentedJpeg
from rig.sim.twins.scene import SceneRenderer, Shot, yuv_to_bgr

# what a frame is made as: the whole view in one piece (not banked), a bank frame of a
# view (every segment with its own noise), the fruit's segments on a view's bank
# frames, a scene seen before composed from its own bank frames
PLAIN, WHOLE, CHANGED, COMPOSED = "plain", "whole", "changed", "composed"
NAP_S = 0.0002  # the render process's naps while frames are coming: ~1/8 of a frame at 20x
IDLE_AFTER_S = 0.05  # and how long without a message before it sleeps until woken
SLOT_WAIT_S = 10.0  # how long a camera waits for a free frame slot before it gives up


@dataclasses.dataclass(frozen=True, slots=True)
class Made:
    """A frame, and what a bank keeps of it: its segments and the view's own (no fruit)."""

    jpeg: bytes
    segments: tuple[bytes, ...] = ()
    own: tuple[bytes, ...] = ()


class FrameMaker:
    """Renders and encodes one camera's frames, given the bank frames each draws on."""

    def __init__(self, renderer: SceneRenderer, width: int, height: int, quality: int) -> None:
        self.renderer = renderer
        self.quality = quality
        self.jpeg = SegmentedJpeg(width, height, quality)

    def make(self, kind: str, shot: Shot, seed: tuple, bank: list[Made]) -> Made:
        rng = np.random.default_rng(seed)
        if kind == PLAIN:
            y, u, v, _ = self.renderer.render(shot, rng)
            return Made(simplejpeg.encode_jpeg_yuv_planes(y, u, v, self.quality, fastdct=True))
        if kind == WHOLE:
            # every segment of the view without the fruit and the leaf, with its own
            # noise; the frame is that with them drawn on
            view = dataclasses.replace(shot, fruit=None, leaf=None)
            y, u, v, _ = self.renderer.render(view, rng)
            own = self.jpeg.encode(yuv_to_bgr(y, u, v))
            segments = self._draw_on(shot, rng, list(own))
            return Made(self.jpeg.splice(segments), tuple(segments), tuple(own))
        pick = rng.integers(0, len(bank), self.jpeg.count).tolist()
        if kind == CHANGED:
            # each segment from one of the view's bank frames, then the fruit drawn on
            views = [bank[k].own[i] for i, k in enumerate(pick)]
            segments = self._draw_on(shot, rng, views)
            return Made(self.jpeg.splice(segments), tuple(segments))
        if kind == COMPOSED:
            segments = [bank[k].segments[i] for i, k in enumerate(pick)]
            return Made(self.jpeg.splice(segments), tuple(segments))
        raise ValueError(f"no such kind of frame: {kind!r}")

    def _draw_on(self, shot: Shot, rng, segments: list[bytes]) -> list[bytes]:
        """`segments` with those the fruit and the leaf cover rendered and encoded afresh."""
        jp = self.jpeg
        drawn = self.renderer.drawn_box(shot)
        if drawn is None:
            return segments
        r0, c0, r1, c1 = jp.cover(drawn)
        x0, y0, x1, y1 = box = jp.pixels(r0, c0, r1, c1)
        y, u, v, _ = self.renderer.render(shot, rng, only=box)
        fresh = jp.encode(
            yuv_to_bgr(
                y[y0:y1, x0:x1],
                u[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2],
                v[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2],
            )
        )
        width = c1 - c0
        for r in range(r0, r1):
            row = (r - r0) * width
            segments[r * jp.cols + c0 : r * jp.cols + c1] = fresh[row : row + width]
        return segments


class FrameThreads:
    """`FrameMaker` on a pool of threads in this process."""

    def __init__(self, maker: FrameMaker, threads: int) -> None:
        self.maker = maker
        self._pool = ThreadPoolExecutor(threads, "sim-camera")
        self._made: dict[int, Future] = {}
        self._ids = itertools.count()

    def submit(
        self, kind: str, shot: Shot, seed: tuple, bank: tuple[int, ...], keep: bool
    ) -> tuple[int, Future]:
        """Ask for a frame; returns its id (for the banks) and a future of its JPEG."""
        job = next(self._ids)
        deps = [self._made[d] for d in bank]
        made = self._pool.submit(self._make, kind, shot, seed, deps)
        if keep:
            self._made[job] = made
        jpeg: Future = Future()
        made.add_done_callback(lambda f: _pass_on(f, jpeg))
        return job, jpeg

    def _make(self, kind, shot, seed, deps: list[Future]) -> Made:
        # the bank frames were asked for earlier: a worker has them or is making them
        return self.maker.make(kind, shot, seed, [d.result() for d in deps])

    def forget(self, jobs) -> None:
        for job in jobs:
            self._made.pop(job, None)

    def close(self) -> None:
        self._pool.shutdown(wait=True)
        self._made.clear()


def _pass_on(made: Future, jpeg: Future) -> None:
    if jpeg.done():  # cancelled: the camera stopped
        return
    error = made.exception()
    if error is None:
        jpeg.set_result(made.result().jpeg)
    else:
        jpeg.set_exception(error)


class FrameProcess:
    """`FrameMaker` in the shared render process; one per camera."""

    def __init__(self, maker: FrameMaker) -> None:
        self._worker = _RenderProcess.shared()
        self._camera = self._worker.open(maker)

    def submit(
        self, kind: str, shot: Shot, seed: tuple, bank: tuple[int, ...], keep: bool
    ) -> tuple[int, "RenderedFrame"]:
        """Ask for a frame; returns its id (for the banks) and a future of its JPEG."""
        return self._worker.submit(self._camera, kind, shot, seed, bank, keep)

    def forget(self, jobs) -> None:
        if jobs:
            self._worker.post(("forget", self._camera, tuple(jobs)))

    def close(self) -> None:
        # on every stop path, also after the process died (that was reported already)
        with contextlib.suppress(RigError):
            self._worker.post(("close", self._camera))


class RenderedFrame:
    """A frame asked of the render process; `result()` waits for its JPEG."""

    def __init__(self, worker: "_RenderProcess", job: int) -> None:
        self._worker, self._job = worker, job

    def result(self) -> bytes:
        return self._worker.collect(self._job)

    def cancel(self) -> bool:
        """Nobody will want it (the camera stopped): its slot goes back to the others."""
        self._worker.release(self._job)
        return True


class _RenderProcess:
    """The one render process of this Python process, and the connection to it."""

    _shared: "_RenderProcess | None" = None
    _shared_lock = threading.Lock()

    @classmethod
    def shared(cls) -> "_RenderProcess":
        with cls._shared_lock:
            if cls._shared is None or not cls._shared.alive():
                cls._shared = cls()
            return cls._shared

    def __init__(self) -> None:
        # A fresh interpreter, not a fork: this process runs threads (devices, the
        # recorder) whose locks a forked child would inherit held. Started as a module
        # on a socket, not by multiprocessing's spawn, which imports the parent's main
        # script again and fails in a script without a `__main__` guard.
        ours, theirs = socket.socketpair()
        # blocking whatever socket.setdefaulttimeout says (the xArm SDK sets 1 s when it
        # connects): under a timeout the descriptors are non-blocking, and Connection's
        # plain writes of a camera's megabytes would fail with EAGAIN
        ours.setblocking(True)
        theirs.setblocking(True)
        frames, inbox = shared_file(FrameRing.SIZE), shared_file(MessageRing.SIZE + 16)
        self._ring = FrameRing(frames, create=True)
        self._inbox = MessageRing(inbox)
        root = str(Path(__file__).resolve().parents[3])  # where `rig` is importable from
        path = os.pathsep.join([root, os.environ.get("PYTHONPATH", "")])
        env = {**os.environ, "PYTHONPATH": path}
        fds = (theirs.fileno(), frames, inbox)
        try:
            self._process = subprocess.Popen(
                [sys.executable, "-m", __name__, *map(str, fds)],
                pass_fds=fds,
                stdin=subprocess.DEVNULL,
                env=env,
                start_new_session=True,  # the terminal's Ctrl-C is for the session, not here
            )
        finally:
            theirs.close()
            os.close(frames)  # the maps hold the memory
            os.close(inbox)
        self._conn = Connection(ours.detach())
        # The world's thread reads finished frames from the ring itself, and talks to
        # the process only to ask for a frame or to wait for one that is not done: a
        # thread woken by I/O waits for the GIL behind the world's thread, and the
        # world's thread then waited on it.
        self._lock = threading.RLock()
        self._ids = itertools.count()
        self._free = deque(range(SLOTS))  # slots no frame still to be read is in
        self._slots: dict[int, int] = {}  # job -> its slot, until read or cancelled
        self._failed: str | None = None
        atexit.register(self.stop)

    def alive(self) -> bool:
        return self._failed is None and self._process.poll() is None

    def open(self, maker: FrameMaker) -> int:
        camera = next(self._ids)
        with self._lock:
            # megabytes, on the socket, which the process reads between frames; its jobs
            # go by the other way, so they wait for its word that it has the camera
            self.send(("open", camera, maker))
            self._wait_for(("opened", camera))
        return camera

    def submit(self, camera: int, kind, shot, seed, bank, keep) -> tuple[int, RenderedFrame]:
        """Ask for a frame, in a free slot. Every camera reads its frames a few behind,
        so one is free unless many cameras run at once; then their reads free slots soon.
        The id is drawn as the job is posted, under one lock: the process makes jobs in
        the order they come and says a job is done once it has made any later one."""
        deadline = time.monotonic() + SLOT_WAIT_S
        while True:
            with self._lock:
                if self._free:
                    job = next(self._ids)
                    slot = self._slots[job] = self._free.popleft()
                    self.post(("job", camera, job, slot, kind, shot, seed, bank, keep))
                    return job, RenderedFrame(self, job)
            if time.monotonic() > deadline:
                raise RigError(
                    f"the simulated camera's render process has all its {SLOTS} frame slots "
                    f"waiting to be read: more cameras at once than it is made for"
                )
            time.sleep(0.001)

    def release(self, job: int) -> None:
        """`job`'s slot is free again: its frame was read, or nobody will read it."""
        with self._lock:
            slot = self._slots.pop(job, None)
            if slot is not None:
                self._free.append(slot)

    def post(self, message: tuple) -> None:
        """A small message, in order with the jobs: by the shared ring, no system call."""
        if not ORDERED_STORES:
            self.send(message)
            return
        payload = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
        with self._lock:
            if self._failed is not None:
                raise RigError(self._failed)
            while not self._inbox.room(len(payload)):  # it is far behind: let it catch up
                if self._process.poll() is not None:
                    self._failed = "the simulated camera's render process stopped"
                    raise RigError(self._failed)
                time.sleep(0.001)
            self._inbox.put(payload)

    def send(self, message: tuple) -> None:
        with self._lock:
            if self._failed is not None:
                raise RigError(self._failed)
            try:
                self._conn.send(message)
            except OSError as e:
                self._failed = f"the simulated camera's render process is gone ({e})"
                raise RigError(self._failed) from e

    def collect(self, job: int) -> bytes:
        """The JPEG of `job`, from the ring; waits for the process's word if not done."""
        with self._lock:
            slot = self._slots.get(job)
            if slot is None:
                raise RigError(f"frame {job} of the simulated camera was read or dropped already")
            made = self._ring.read(slot, job) if ORDERED_STORES else None
            if made is None:
                self.send(("wait", job))
                self._wait_for(("done", job))
                made = self._ring.read(slot, job)
            self.release(job)
        if made is None:
            raise RigError(f"the simulated camera lost frame {job}: its slot was written over")
        data, status = made
        if status != OK:
            raise RigError(f"the simulated camera failed: {data.decode()}")
        return data

    def _wait_for(self, word: tuple) -> None:
        try:
            while self._conn.recv() != word:
                pass
        except (EOFError, OSError) as e:
            self._failed = f"the simulated camera's render process stopped ({type(e).__name__})"
            raise RigError(self._failed) from e

    def stop(self) -> None:
        with self._lock, contextlib.suppress(RigError, OSError):
            self.send(("stop",))
        try:
            self._process.wait(2.0)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()
        self._conn.close()
        self._ring.close()
        self._inbox.close()


def serve(conn: Connection, ring: FrameRing, inbox: MessageRing) -> None:
    """The render process: make frames as asked, in order, until told to stop."""
    # OpenCV's own worker threads split each call over every core; here they only take
    # the world's core, and waking and waiting for them took a third of this process's CPU
    cv2.setNumThreads(1)
    try:
        _serve(conn, ring, inbox)
    except (EOFError, OSError):  # the session's process has gone
        return


def _serve(conn: Connection, ring: FrameRing, inbox: MessageRing) -> None:
    makers: dict[int, FrameMaker] = {}
    banks: dict[int, dict[int, Made]] = {}
    work: deque = deque()  # what was asked, in order, not yet done
    waiting: list[int] = []  # jobs the session waits for
    done = -1  # the last job made (job ids only grow)
    heard = time.monotonic()
    while True:
        # take every message that has come before making the next frame, so that a wait
        # is answered as soon as its frame is done, not after the frames behind it
        if conn.poll():
            message = conn.recv()
            op = message[0]
            if op == "wait":
                if message[1] <= done:
                    conn.send(("done", message[1]))
                else:
                    waiting.append(message[1])
            elif op == "open":
                makers[message[1]], banks[message[1]] = message[2], {}
                conn.send(("opened", message[1]))
            elif op == "stop":
                return
            else:  # where the ring's stores may be seen out of order, all comes this way
                work.append(message)
            continue
        payload = inbox.get()
        if payload is not None:
            work.append(pickle.loads(payload))
            heard = time.monotonic()
            continue
        if not work:
            # nothing to do: short naps while frames are coming (the session asks for
            # them without a system call, so nothing wakes this process); once they
            # have stopped, sleep until the session writes on the socket, as it does
            # when it waits for a frame asked for meanwhile
            if time.monotonic() - heard < IDLE_AFTER_S:
                time.sleep(NAP_S)
            else:
                conn.poll(None)
                heard = time.monotonic()
            continue
        message = work.popleft()
        op = message[0]
        if op == "job":
            _, camera, job, slot, kind, shot, seed, bank, keep = message
            try:
                kept = banks[camera]
                made = makers[camera].make(kind, shot, seed, [kept[d] for d in bank])
            except Exception as e:  # reported to the camera, whose session stops on it
                ring.write(slot, job, f"{type(e).__name__}: {e}".encode(), FAILED)
            else:
                if keep:
                    kept[job] = made
                ring.write(slot, job, made.jpeg)
            done = job
            for wanted in [w for w in waiting if w <= done]:
                waiting.remove(wanted)
                conn.send(("done", wanted))
        elif op == "forget":
            kept = banks.get(message[1], {})
            for job in message[2]:
                kept.pop(job, None)
        elif op == "close":
            makers.pop(message[1], None)
            banks.pop(message[1], None)


if __name__ == "__main__":  # the render process, started by `_RenderProcess`
    serve(
        Connection(int(sys.argv[1])),
        FrameRing(int(sys.argv[2]), create=False),
        MessageRing(int(sys.argv[3])),
    )
