"""The live view's cost to recording: the simulated rig's real-time factor with and without it.

    .venv/bin/python bench/bench_live.py            # --trials 3 --rounds 2 --seed 7

Each round records the same `slip` trials (seed 7) on the built-in simulated rig,
unpaced (as fast as the CPU allows: the recorder's and the simulation's throughput),
four ways, one after the other in the same process:

- *no server*: `start_session(..., realtime=False)`, as `rig run --headless`;
- *server, no client*: `live=0` (a Foxglove WebSocket server on a free port);
- *fast client*: the same, with a viewer in a process of its own (the client of
  `tests/foxglove_client.py`) subscribed to every channel, reading as fast as it can;
- *slow client*: a viewer that sleeps `--slow-ms` after every message it reads.

*x real time* = session seconds / wall seconds of `SessionRun.run()` (connect to close);
*ratio* = that of the configuration over *no server* in the same round. The recorder's
own drops (every trial file must hold every sample) and the live server's sent and
dropped samples are reported beside it. Figures go to `bench/results/live.json`.
"""

import argparse
import json
import multiprocessing
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from machine import machine  # bench/machine.py, beside this script
from protocols import start_session  # noqa: E402
from tests.foxglove_client import FoxgloveClient  # noqa: E402

RESULTS = Path(__file__).parent / "results"
CONFIGS = ("no server", "server, no client", "fast client", "slow client")


def _viewer(url: str, delay_s: float, ready, stop, counts) -> None:
    """A viewer in its own process, as Foxglove would be: subscribe, read, count."""
    client = FoxgloveClient(url, delay_s=delay_s, keep_payloads=False).start()
    ready.set()
    while not stop.is_set() and not client.closed_by_server:
        time.sleep(0.05)
    counts.put(sum(len(m) for m in client.stop().messages.values()))


def one(config: str, trials: int, seed: int, out: Path, slow_s: float) -> dict:
    live = None if config == "no server" else 0
    run = start_session("slip", trials, seed=seed, out=out, realtime=False, live=live)
    viewer, received = None, None
    ctx = multiprocessing.get_context("spawn")
    ready, stop, counts = ctx.Event(), ctx.Event(), ctx.Queue()
    try:
        if config.endswith("client") and "no client" not in config:
            delay = slow_s if config == "slow client" else 0.0
            viewer = ctx.Process(target=_viewer, args=(run.live.url, delay, ready, stop, counts))
            viewer.start()
            if not ready.wait(60):
                raise SystemExit("the viewer did not subscribe in 60 s")
        start = time.perf_counter()
        results = run.run()
        wall = time.perf_counter() - start
        sim = run.rig.clock.now_ns() / 1e9
    finally:
        if viewer is not None:
            stop.set()
            received = counts.get(timeout=60)
            viewer.join(30)
        run.close()
    row = {
        "config": config,
        "wall_s": round(wall, 3),
        "sim_s": round(sim, 3),
        "x_real_time": round(sim / wall, 2),
        "recorder_dropped": sum(sum(r.stats.dropped.values()) for r in results if r.stats),
        "messages_recorded": sum(sum(r.stats.messages.values()) for r in results if r.stats),
    }
    if run.live is not None:
        stats = run.live.stats()
        row["live_sent"], row["live_dropped"] = (
            sum(stats.sent.values()),
            sum(stats.dropped.values()),
        )
    if received is not None:
        row["client_received"] = received
    return row


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=3)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--slow-ms", type=float, default=10.0, help="the slow client's delay")
    p.add_argument("--out", type=Path, default=RESULTS / "live.json")
    args = p.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-live-") as tmp:
        one("no server", 1, args.seed, Path(tmp), 0)  # imports and caches, not timed
        for r in range(args.rounds):
            round_rows = []
            for config in CONFIGS:
                load = os.getloadavg()[0]
                row = one(config, args.trials, args.seed, Path(tmp), args.slow_ms / 1000)
                row.update(round=r + 1, load_before=round(load, 2))
                round_rows.append(row)
            base = round_rows[0]["x_real_time"]
            for row in round_rows:
                row["ratio_to_no_server"] = round(row["x_real_time"] / base, 3)
                extra = "".join(
                    f"  {k} {row[k]}"
                    for k in ("live_sent", "live_dropped", "client_received")
                    if k in row
                )
                print(
                    f"round {r + 1} {row['config']:>17}: {row['x_real_time']:6.1f}x real time "
                    f"(ratio {row['ratio_to_no_server']:.3f})  recorder dropped "
                    f"{row['recorder_dropped']}{extra}  load {row['load_before']:.1f}",
                    flush=True,
                )
            rows += round_rows
    result = {
        "trials": args.trials,
        "seed": args.seed,
        "slow_ms": args.slow_ms,
        "machine": machine(),
        "rows": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
