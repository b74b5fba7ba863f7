"""`python -m rig.sim.wire.fake_xarm --host 127.0.0.2`: serve a fake xArm until Ctrl-C."""

import argparse
import threading

from rig.errors import ConfigError
from rig.sim.wire.fake_xarm.server import CONTROL_PORT, DEFAULT_VERSION, FakeXArm


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rig.sim.wire.fake_xarm", description=__doc__)
    parser.add_argument("--host", default="127.0.0.2", help="a 127.0.0.N address of its own")
    parser.add_argument(
        "--control-port",
        type=int,
        default=CONTROL_PORT,
        help=f"{CONTROL_PORT} unless given (502, a real controller's, needs root); a rig file "
        "reaches it with the same arm.control_port",
    )
    parser.add_argument("--version", default=DEFAULT_VERSION, help="what GET_VERSION answers")
    args = parser.parse_args(argv)
    if not 0 < args.control_port < 65536:
        raise ConfigError(f"--control-port is a TCP port, 1 to 65535, not {args.control_port}")
    fake = FakeXArm(args.host, args.control_port, version=args.version).start()
    print(f"{fake.listening()}; Ctrl-C stops it", flush=True)
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        fake.stop()
    return 0


if __name__ == "__main__":
    main()
