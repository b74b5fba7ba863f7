"""The wire-level simulated rig: every real driver against a simulator on its transport.

One `SimWorld` couples them, advanced in real time by the simulated sensor board as it
writes frames into its pty: the fake xArm controller's TCP drives the gripper, its
controller outputs drive the valve and the magnet, and the board's frames (with the
load cell on its bridge ADC) carry what the physics makes of that. The camera is a
video file of the simulated view, replayed through the real OpenCV capture path. The
simulated operator seats each tomato and presses release through the runner, as on the
in-process simulated rig.
"""

import os
import tempfile
import threading
from pathlib import Path

import cv2
import numpy as np

from rig.config import (
    ArduinoBoardConfig,
    BoardAdcLoadCellConfig,
    OpenCVCameraConfig,
    OutputsConfig,
    RigConfig,
    XArmAnalogPressureConfig,
    XArmConfig,
    XArmOutputConfig,
)
from rig.errors import RigError
from rig.sim.physics.operator import SimOperator
from rig.sim.physics.world import SimWorld
from rig.sim.twins.board import SimSensorBoard
from rig.sim.twins.camera import SimCamera
from rig.sim.twins.loadcell import pulling_force_n
from rig.sim.wire.board_source import LOADCELL_NOISE_COUNTS, NEWTONS_PER_COUNT
from rig.sim.wire.fake_xarm import FakeXArm
from rig.sim.wire.fake_xarm.server import CONTROL_PORT
from rig.sim.wire.pty_board import PtyBoard
from rig.sim.wire.truth import WireTruthStream

VALVE_PIN, MAGNET_PIN = 0, 1
PRESSURE_PIN, PRESSURE_VOLTS = 0, 5.0  # AO0; 5 V sets the working pressure
CAMERA_SECONDS = 10
# The simulated board is a thread of this process, so it shares the GIL with the drivers,
# the recorder and the runner: on a loaded 2-core machine it has been held up for 331 ms
# (a CI run). A real board's watchdog is 100 ms; a simulator's has to outwait its host, and
# stay under the recording's own 1 s watchdog (qa.stall_timeout_s), so that a stall is
# reported by the board driver, with its hint, and not as a silent stream.
WIRE_SIM_STALL_TIMEOUT_S = 0.6


def own_loopback_host() -> str:
    """A 127.x.y.1 address of this process's own (the whole of 127/8 is loopback on Linux)."""
    pid = os.getpid()
    return f"127.{(pid >> 8) % 250 + 2}.{pid % 256}.1"


class _DrivenSource:
    """Raw counts for the pty board from a world that the fake controller drives."""

    loadcell = True

    def __init__(self, rig: "WireSimRig") -> None:
        self.rig = rig
        self.board = SimSensorBoard(rig.world, rig.config.board.rate_hz)
        self._pressure = rig.config.outputs.pressure is not None
        # The outputs as they stand before anything is seated. The world hears of a change
        # only, and the first frame may come after the operator has hung the string and
        # before the runner's engage reaches the controller: had the first frame set the
        # world's magnet, it would have read the idle pin as a release (a CI run recorded a
        # "pick" with no release fired).
        self._valve = self._magnet = False
        if rig.fake is not None:
            outputs = rig.fake.cgpio_outputs
            self._valve, self._magnet = bool(outputs[VALVE_PIN]), bool(outputs[MAGNET_PIN])
        rig.world.valve_on = self._valve
        rig.world.set_magnet(self._magnet)

    def __call__(self, t_ns: int):
        rig, world = self.rig, self.rig.world
        fake, pty_board = rig.fake, rig.board
        if fake is None or pty_board is None:  # the pty board runs only between start and stop
            raise RigError("the wire-level simulators are not running")
        outputs, analog = fake.outputs if self._pressure else (fake.cgpio_outputs, None)
        with rig.lock:
            valve, magnet = bool(outputs[VALVE_PIN]), bool(outputs[MAGNET_PIN])
            if valve != self._valve:
                world.valve_on = self._valve = valve
            if magnet != self._magnet:
                self._magnet = magnet
                world.set_magnet(magnet)
            if analog is not None:  # the regulator on AO0 sets the valve's pressure
                volts = analog[PRESSURE_PIN]
                world.pressure_setting = volts / PRESSURE_VOLTS if valve else 1.0
            if pty_board.booted:  # t_ns counts from the board's origin on the host clock
                host_ns = pty_board.monotonic_ns(t_ns)
                world.advance_following(t_ns, fake.position_at(host_ns / 1e9))
            else:  # a frame handed over by hand, before any sketch ran: no time to read at
                world.advance_following(t_ns, fake.position)
            for truth in rig.truths:
                truth.sample(pty_board.monotonic_ns(t_ns), world)
            imu, adc = self.board.raw_counts(t_ns)
            noise = world.noise.normal(0, LOADCELL_NOISE_COUNTS)
            count = round(pulling_force_n(world) / NEWTONS_PER_COUNT + noise)
        return tuple(tuple(int(c) for c in row) for row in imu), adc, int(count)


class _LockedOperator:
    """The simulated operator, seating tomatoes in a world another thread advances."""

    def __init__(self, operator: SimOperator, lock: threading.RLock) -> None:
        self._operator, self._lock = operator, lock

    @property
    def press_release(self):
        return self._operator.press_release

    @press_release.setter
    def press_release(self, callback) -> None:
        self._operator.press_release = callback

    def seat(self, trial_index: int, on_magnet: bool) -> None:
        with self._lock:
            self._operator.seat(trial_index, on_magnet)

    def unseat(self) -> None:
        with self._lock:
            self._operator.unseat()


class WireSimRig:
    """Start the fake xArm, the pty board and the camera file; give the rig file for them.

    Use as a context manager. The fake controller needs a loopback address of its own
    (the SDK's report ports are fixed, so two fakes cannot share one): by default one of
    this process's (`own_loopback_host()`), so two wire-level runs on one machine never
    meet. It listens on `control_port`, unprivileged by default, and `rig_config()` tells
    the driver both: nothing here needs root.
    """

    def __init__(
        self,
        config: RigConfig,
        seed: int,
        specimens,
        host: str | None = None,
        control_port: int = CONTROL_PORT,
        workdir: Path | None = None,
        drift_ppm: float = 2000.0,
        corrupt: float = 0.0,
        drop: float = 0.0,
    ) -> None:
        self.config = config
        self.seed = seed
        self.specimens = specimens
        self.host = host or own_loopback_host()
        self.control_port = control_port
        self.drift_ppm = drift_ppm
        self.corrupt, self.drop = corrupt, drop  # fault injection on the board's link
        self._given_workdir = workdir
        self._tmp: tempfile.TemporaryDirectory | None = None
        self.workdir = Path(workdir) if workdir else Path()
        self.lock = threading.RLock()
        self.world = SimWorld(config, seed)
        self.fake: FakeXArm | None = None
        self.board: PtyBoard | None = None
        self.operator = _LockedOperator(SimOperator(self.world, specimens), self.lock)
        self.truths: list[WireTruthStream] = []

    def __enter__(self) -> "WireSimRig":
        if self._given_workdir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="rig-wire-sim-")
            self.workdir = Path(self._tmp.name)
        try:
            self._start()
        except BaseException:
            self.__exit__()  # a simulator that did start (and the folder) goes again
            raise
        return self

    def _start(self) -> None:
        home = tuple(self.config.motion.home.to_pose().as_list())
        self.fake = FakeXArm(self.host, self.control_port, home=home).start()
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.camera_file = self.workdir / "camera.avi"
        _write_camera_file(self.camera_file, self.config, self.seed)
        self.board = PtyBoard(
            _DrivenSource(self),
            rate_hz=self.config.board.rate_hz,
            drift_ppm=self.drift_ppm,
            seed=self.seed,
            link=str(self.workdir / "board"),
            loadcell=True,
            corrupt=self.corrupt,
            drop=self.drop,
            keep_log=bool(self.corrupt or self.drop),  # what was sent, to check what arrived
        ).start()

    def __exit__(self, *exc: object) -> None:
        try:
            if self.board is not None:
                self.board.close()
            if self.fake is not None:
                self.fake.stop()
        finally:
            if self._tmp is not None:
                self._tmp.cleanup()
                self._tmp = None

    def truth_stream(self, clock) -> WireTruthStream:
        """`/sim/truth` of this world, on `clock` (the session clock of the built rig)."""
        stream = WireTruthStream(self.config.board.rate_hz, clock.to_session_ns)
        with self.lock:
            self.truths.append(stream)
        return stream

    def rig_config(self) -> RigConfig:
        """The rig file for the real drivers, pointed at these simulators."""
        outputs = self.config.outputs
        return self.config.model_copy(
            update={
                "name": f"{self.config.name} (wire-level simulators)",
                "arm": XArmConfig(kind="xarm", ip=self.host, control_port=self.control_port),
                "board": ArduinoBoardConfig(
                    kind="arduino",
                    port=str(self.workdir / "board"),
                    rate_hz=self.config.board.rate_hz,
                    stall_timeout_s=WIRE_SIM_STALL_TIMEOUT_S,
                ),
                "loadcell": BoardAdcLoadCellConfig(
                    kind="board_adc", newtons_per_count=NEWTONS_PER_COUNT
                ),
                "camera": OpenCVCameraConfig(
                    kind="opencv", device=str(self.camera_file), loop=True
                ),
                "outputs": OutputsConfig(
                    valve=XArmOutputConfig(
                        kind="xarm_controller_gpio",
                        pin=VALVE_PIN,
                        safe_state=outputs.valve.safe_state,
                    ),
                    magnet=XArmOutputConfig(
                        kind="xarm_controller_gpio",
                        pin=MAGNET_PIN,
                        safe_state=outputs.magnet.safe_state,
                    ),
                    pressure=(
                        XArmAnalogPressureConfig(
                            kind="xarm_controller_analog",
                            pin=PRESSURE_PIN,
                            volts_at_working=PRESSURE_VOLTS,
                            max_fraction=outputs.pressure.max_fraction,
                            safe_fraction=outputs.pressure.safe_fraction,
                        )
                        if outputs.pressure is not None
                        else None
                    ),
                ),
            }
        )


def _write_camera_file(path: Path, config: RigConfig, seed: int) -> None:
    """Ten seconds of the simulated camera's view of a seated tomato, as MJPG."""
    cam = config.camera
    width, height, fps = cam.width, cam.height, 30.0
    renderer = SimCamera(SimWorld(config, seed), width, height, fps)
    writer = cv2.VideoWriter(os.fspath(path), cv2.VideoWriter.fourcc(*"MJPG"), fps, (width, height))
    try:
        for i in range(int(CAMERA_SECONDS * fps)):
            closing = min(1.0, i / 15)
            jpeg = renderer._render((27.0, 0.0, round(closing, 2)))
            frame = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
            if frame is None:
                raise RigError("the simulated camera rendered a JPEG that does not decode")
            writer.write(frame)
    finally:
        writer.release()
