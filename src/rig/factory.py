"""The one place that turns a rig file into connected devices. Explicit, lazy imports."""

from rig.assembly import Rig
from rig.config import RigConfig
from rig.errors import ConfigError
from rig.safety import motion_check


def build_rig(config: RigConfig, seed: int, specimens=None, realtime: bool = False) -> Rig:
    """Make (not connect) the devices the rig file names.

    The simulated rig is all-or-nothing: its devices share one world.
    """
    if config.is_simulated:
        return _build_sim(config, seed, specimens or [], realtime)
    kinds = {
        "arm": config.arm.kind,
        "board": config.board.kind,
        "loadcell": config.loadcell.kind,
        "camera": config.camera.kind,
        "outputs.valve": config.outputs.valve.kind,
        "outputs.magnet": config.outputs.magnet.kind,
    }
    sim = [k for k, v in kinds.items() if v == "sim"]
    if sim:
        raise ConfigError(
            f"{', '.join(sim)} {'is' if len(sim) == 1 else 'are'} simulated but the rest of the "
            "rig is real; simulated devices share one world, so use them all or none"
        )
    raise ConfigError(
        "the real hardware backends (xarm, arduino, opencv, board_adc, serial_amplifier) are not "
        "in this version yet; run the simulated rig (no --rig) until they land"
    )


def _build_sim(config: RigConfig, seed: int, specimens, realtime: bool) -> Rig:
    from rig.sim.arm import SimArm
    from rig.sim.board import SimSensorBoard
    from rig.sim.camera import SimCamera
    from rig.sim.clock import SimClock
    from rig.sim.loadcell import SimLoadCell
    from rig.sim.operator import SimOperator
    from rig.sim.outputs import SimMagnet, SimValve
    from rig.sim.truth import SimTruthStream
    from rig.sim.world import SimWorld

    world = SimWorld(config, seed)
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
        streams=[board, loadcell, camera, arm, truth],
        operator=SimOperator(world, specimens),
        world=world,
    )
