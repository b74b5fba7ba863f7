"""The realistic camera's render process: the same bytes as in this process, and a
clear error, not a hang, when the process is gone."""

import socket
import sys
import threading

import numpy as np
import pytest
import simplejpeg

from rig.errors import RigError
from rig.sim.twins.camera_frames import (
    PLAIN,
    WHOLE,
    FrameMaker,
    FrameProcess,
    FrameThreads,
    _RenderProcess,
)
from rig.sim.twins.frame_ring import SLOTS
from rig.sim.twins.scene import SceneRenderer, Shot

WIDTH, HEIGHT = 320, 180


def _maker() -> FrameMaker:
    renderer = SceneRenderer(
        WIDTH,
        HEIGHT,
        np.random.default_rng(1),
        np.random.default_rng(2),
        (1.0, 5000.0, 0.3),
    )
    return FrameMaker(renderer, WIDTH, HEIGHT, 85)


def _shot(index: int) -> Shot:
    fruit = (160.0 + index, 90.0, 30.0, 28.0, 10.0, 5.0, 200.0, 0.8, (0.2, -0.3, 0.7))
    return Shot(index, fruit, (0.5, 0.2), 0.0, None, 1.0, (0.0, 0.0), 2.0)


def _frames(maker, shots) -> list[bytes]:
    asked = [maker.submit(kind, shot, (7, shot.index), (), False) for kind, shot in shots]
    return [future.result() for _, future in asked]


def test_frames_made_in_the_process_are_those_made_on_threads():
    shots = [(PLAIN, _shot(i)) for i in range(3)] + [(WHOLE, _shot(3))]
    threads = FrameThreads(_maker(), 2)
    process = FrameProcess(_maker())
    try:
        here, there = _frames(threads, shots), _frames(process, shots)
    finally:
        threads.close()
        process.close()
    assert here == there
    assert len(set(here)) == 4  # each frame its own noise and fruit position
    image = simplejpeg.decode_jpeg(there[0])
    assert image.shape == (HEIGHT, WIDTH, 3)


def test_a_render_process_that_died_is_an_error_that_says_so():
    process = FrameProcess(_maker())
    worker = process._worker
    try:
        worker._process.kill()
        worker._process.wait()
        with pytest.raises(RigError, match="render process"):
            _frames(process, [(PLAIN, _shot(0))])
        process.close()  # the camera's stop path: nothing more to say, nothing raised
        # the next camera gets a fresh process
        again = FrameProcess(_maker())
        assert again._worker is not worker
        assert len(_frames(again, [(PLAIN, _shot(1))])) == 1
        again.close()
    finally:
        worker.stop()


def test_a_process_wide_socket_timeout_does_not_break_the_render_process():
    # the xArm SDK sets socket.setdefaulttimeout(1) when it connects, which makes every
    # socket made afterwards non-blocking underneath: a camera's megabytes of setup then
    # failed with EAGAIN before the render process had read them
    before = socket.getdefaulttimeout()  # whatever an earlier test left: put back after
    socket.setdefaulttimeout(1.0)
    try:
        worker = _RenderProcess()
    finally:
        socket.setdefaulttimeout(before)
    try:
        camera = worker.open(_maker())
        _, frame = worker.submit(camera, PLAIN, _shot(0), (7, 0), (), False)
        assert simplejpeg.decode_jpeg(frame.result()).shape == (HEIGHT, WIDTH, 3)
    finally:
        worker.stop()


def test_a_camera_that_falls_behind_still_gets_its_frames():
    # two sessions in one process (a study's sessions on a Dask worker's threads) share
    # the render process: one camera's frame waits uncollected while the other's thread
    # runs ahead by more frames than the shared memory has slots
    slow, fast = FrameProcess(_maker()), FrameProcess(_maker())
    try:
        _, waiting = slow.submit(PLAIN, _shot(0), (7, 0), (), False)
        in_flight, ahead = [], []
        for i in range(1, 2 * SLOTS + 1):  # as a camera does: three frames behind
            in_flight.append(fast.submit(PLAIN, _shot(i % 40), (7, i), (), False)[1])
            if len(in_flight) > 3:
                ahead.append(in_flight.pop(0).result())
        assert len(ahead) == 2 * SLOTS - 3 and len(set(ahead)) == len(ahead)
        alone = FrameThreads(_maker(), 1)
        try:
            assert waiting.result() == _frames(alone, [(PLAIN, _shot(0))])[0]
        finally:
            alone.close()
    finally:
        slow.close()
        fast.close()


def test_cameras_on_threads_of_one_process_each_get_every_frame():
    # a study's sessions on one Dask worker's threads: jobs of several cameras reach the
    # process in the order their ids were drawn, or a wait for a job is answered "done"
    # once a later job is made, before its own; a tiny switch interval makes the
    # threads change hands between drawing an id and posting the job
    cameras = [FrameProcess(_maker()) for _ in range(3)]
    errors: list[str] = []

    def run(camera) -> None:
        try:
            in_flight = []
            for i in range(300):
                in_flight.append(camera.submit(PLAIN, _shot(i % 40), (7, i), (), False)[1])
                if len(in_flight) > 3:
                    in_flight.pop(0).result()
            for frame in in_flight:
                frame.result()
        except RigError as e:
            errors.append(str(e))

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=run, args=(c,)) for c in cameras]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(interval)
        for camera in cameras:
            camera.close()
    assert errors == []
