"""The one place that turns a rig file into connected devices. Explicit, lazy imports."""

from rig.assembly import Rig
from rig.config import RigConfig
from rig.errors import ConfigError
from rig.interfaces import SimulatedPerson
from rig.safety import motion_check


def build_rig(
    config: RigConfig,
    seed: int,
    specimens=None,
    realtime: bool = False,
    person: SimulatedPerson | None = None,
    clock_start_ns: int = 0,
) -> Rig:
    """Make (not connect) the devices the rig file names.

    The simulated rig is all-or-nothing: its devices share one world. `person` is the
    simulated operator of the wire-level simulators, whose world is outside the rig.
    `clock_start_ns` is where the session clock starts (a resumed session's goes on).
    """
    if config.is_simulated:
        return _build_sim(config, seed, specimens or [], realtime, clock_start_ns)
    kinds = {
        "arm": config.arm.kind,
        "board": config.board.kind,
        "loadcell": config.loadcell.kind,
        "camera": config.camera.kind,
        "outputs.valve": config.outputs.valve.kind,
        "outputs.magnet": config.outputs.magnet.kind,
    }
    if config.outputs.pressure is not None:
        kinds["outputs.pressure"] = config.outputs.pressure.kind
    sim = [k for k, v in kinds.items() if v == "sim"]
    if sim:
        raise ConfigError(
            f"{', '.join(sim)} {'is' if len(sim) == 1 else 'are'} simulated but the rest of the "
            "rig is real; simulated devices share one world, so use them all or none"
        )
    return _build_real(config, person, clock_start_ns)


def _build_real(config: RigConfig, person: SimulatedPerson | None, clock_start_ns: int = 0) -> Rig:
    from rig.board import ArduinoBoard
    from rig.camera import OpenCVCamera
    from rig.clock import MonotonicClock
    from rig.xarm import XArm, XArmOutput

    clock = MonotonicClock(clock_start_ns)
    a = config.arm
    arm = XArm(
        a.ip,
        motion_check(config.workspace.to_workspace()),
        clock,
        home=config.motion.home.to_pose(),
        collision_sensitivity=a.collision_sensitivity,
        tcp_load_kg=a.tcp_load_kg,
        tcp_load_com_mm=a.tcp_load_com_mm,
        report_port=a.report_port,
        control_port=a.control_port,
    )
    o = config.outputs
    valve = XArmOutput(arm, o.valve.kind, o.valve.pin, o.valve.active_high, name="gripper valve")
    magnet = XArmOutput(
        arm, o.magnet.kind, o.magnet.pin, o.magnet.active_high, name="release magnet"
    )
    pressure = None
    if o.pressure is not None:
        from rig.xarm.output import XArmAnalogOutput

        p = o.pressure
        pressure = XArmAnalogOutput(
            arm, p.pin, p.volts_at_working, p.max_fraction, p.safe_fraction
        )
    b = config.board
    board = ArduinoBoard(
        b.port,
        clock=clock,
        baud=b.baud,
        rate_hz=b.rate_hz,
        calibration=config.calibration.imu.model_dump(),
        has_loadcell=config.loadcell.kind == "board_adc",
        stall_timeout_s=b.stall_timeout_s,
    )
    loadcell = _build_loadcell(config, board, clock)
    c = config.camera
    camera = OpenCVCamera(
        c.device,
        clock,
        c.width,
        c.height,
        c.fps,
        # the kernel stamps V4L2 frames on CLOCK_MONOTONIC, the session clock's source
        monotonic_to_session=clock.to_session_ns,
        stall_timeout_s=c.stall_timeout_s,
        loop=c.loop,
    )
    return Rig(
        config=config,
        arm=arm,
        valve=valve,
        magnet=magnet,
        board=board,
        loadcell=loadcell,
        camera=camera,
        clock=clock,
        person=person,
        pressure=pressure,
    )


def _build_loadcell(config: RigConfig, board, clock):
    cfg = config.loadcell
    match cfg.kind:
        case "board_adc":
            from rig.loadcell import BoardAdcLoadCell

            return BoardAdcLoadCell(board, cfg.newtons_per_count, cfg.tare_counts)
        case "serial_amplifier":
            from rig.loadcell import SerialLoadCell

            return SerialLoadCell(
                cfg.port,
                cfg.baud,
                cfg.newtons_per_unit,
                clock,
                rate_hz=cfg.rate_hz,
                stall_timeout_s=cfg.stall_timeout_s,
            )
    raise ConfigError(f"loadcell.kind {cfg.kind!r} has no real backend")


def _build_sim(config: RigConfig, seed: int, specimens, realtime: bool, start_ns: int = 0) -> Rig:
    from rig.sim.physics.operator import SimOperator
    from rig.sim.physics.world import SimWorld
    from rig.sim.twins.arm import SimArm
    from rig.sim.twins.board import SimSensorBoard
    from rig.sim.twins.camera import SimCamera
    from rig.sim.twins.clock import SimClock
    from rig.sim.twins.loadcell import SimLoadCell
    from rig.sim.twins.outputs import SimMagnet, SimPressureRegulator, SimValve
    from rig.sim.twins.truth import SimTruthStream

    world = SimWorld(config, seed, start_ns)
    arm = SimArm(world, motion_check(config.workspace.to_workspace()))
    board = SimSensorBoard(world, config.board.rate_hz, config.board.clock_drift_ppm)
    loadcell = SimLoadCell(world, config.loadcell.rate_hz, config.loadcell.noise_n)
    cam = config.camera
    camera = SimCamera(world, cam.width, cam.height, cam.fps, cam.jpeg_quality)
    truth = SimTruthStream(world, config.board.rate_hz)
    return Rig(
        config=config,
        arm=arm,
        valve=SimValve(world),
        magnet=SimMagnet(world),
        board=board,
        loadcell=loadcell,
        camera=camera,
        clock=SimClock(world, realtime=realtime),
        extra_streams=(truth,),
        person=SimOperator(world, specimens),
        pressure=(
            SimPressureRegulator(world, config.outputs.pressure.max_fraction)
            if config.outputs.pressure is not None
            else None
        ),
    )


def draw_specimens(config: RigConfig, rng, n: int) -> list:
    """The `n` simulated specimens (tomato, string, operator) that `rng` draws for `config`.

    Drawn from the rig file's `[sim]` ranges; the wire-level simulators take them too,
    so pass `config.simulated()` for a rig whose devices are real.
    """
    from rig.sim import draw_specimens as draw

    return draw(rng, config.sim, n)


def wire_simulators(
    config: RigConfig, seed: int, specimens=None, host: str | None = None, **faults
):
    """Every simulator on its real transport (a context manager): see `rig.sim.wire.wire_rig`.

    Its `rig_config()` is the rig file for the real drivers; build it with `build_rig`,
    giving its `operator` as the rig's `person`.
    """
    from rig.sim.wire.wire_rig import WireSimRig

    return WireSimRig(config, seed, specimens or [], host=host, **faults)


def simulator_main(name: str):
    """The command-line entry of one wire-level simulator: `board` or `xarm`."""
    match name:
        case "board":
            from rig.sim.wire.pty_board import main
        case "xarm":
            from rig.sim.wire.fake_xarm.__main__ import main
        case _:
            raise ConfigError(f"no simulator called {name!r}; there are: board, xarm")
    return main
