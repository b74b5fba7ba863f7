"""The sensor board's host side: clock-fit accuracy, and frames lost over a real-time stream.

(a) Clock fit. `--fit-seconds` (default 300) of 150 Hz frames through a 3000 ppm
    `micros()`, 4.096 ms USB bursts and host spikes (`rig.sim.wire.usb_link.synthetic_pairs`:
    2 % of flushes late by an exponential 3 ms, 0.2 % by 10–40 ms), for `--seeds` seeds.
    Each frame's time is estimated online, as the driver does it, by the lower-envelope
    fit (`rig.board.ClockFit`) and by the baseline: a plain least-squares line of t_rx
    on t_dev over the same sliding 30 s window, refitted once a second. Errors are
    against the true send times, after a 10 s warm-up.

(b) Streaming. `--seconds` (default 600) of real time from the pty board simulator
    (3000 ppm, USB bursts, no injected faults) into the real `ArduinoBoard` in this
    process, the simulator in a process of its own (as the board is its own device).
    Counts what the simulator sent and what the host accepted, lost (gaps in seq) or
    found damaged, and any watchdog faults (counted; the stream goes on); the receive
    delay (publish − capture) and the fitted capture time's error, both against the
    simulator's true capture times.

Run from the repository root:

    .venv/bin/python bench/bench_board.py [--seconds 600] [--fit-seconds 300] [--seeds 5]

It prints both tables and writes bench/results/board.json.
"""

import argparse
import json
import multiprocessing
import time
from pathlib import Path

import numpy as np

from machine import machine  # bench/machine.py, beside this script
from rig.board import ArduinoBoard, ClockFit
from rig.board.clockfit import REFIT_US, WINDOW_US
from rig.clock import MonotonicClock
from rig.sim.wire.pty_board import PtyBoard
from rig.sim.wire.usb_link import synthetic_pairs

RESULTS = Path(__file__).resolve().parent / "results"
WARMUP_S = 10.0
RATE_HZ = 150.0


def least_squares_online(t_us: np.ndarray, rx_ns: np.ndarray) -> np.ndarray:
    """The baseline: t_rx ≈ a + b·t_dev by least squares over every point of the window."""
    x = t_us.astype(np.int64)
    x = x + np.concatenate([[0], np.cumsum(np.diff(x) < 0)]) * (1 << 32)  # unwrap
    y = rx_ns.astype(np.float64) - 1000.0 * x
    out = np.empty(len(x))
    line = (float(x[0]), float(y[0]), 0.0)
    next_refit = x[0] + REFIT_US
    for i in range(len(x)):
        if x[i] >= next_refit:
            next_refit = x[i] + REFIT_US
            lo = np.searchsorted(x, x[i] - WINDOW_US)
            xs, ys = x[lo : i + 1].astype(np.float64), y[lo : i + 1]
            x0 = xs.mean()
            slope = np.polyfit(xs - x0, ys, 1)[0] if len(xs) > 2 else 0.0
            line = (x0, ys.mean(), slope)
        x0, y0, slope = line
        out[i] = 1000.0 * x[i] + y0 + slope * (x[i] - x0)
    return out


def summarise(errors_ms: np.ndarray) -> dict:
    return {
        "std_ms": float(errors_ms.std()),
        "mean_ms": float(errors_ms.mean()),
        "max_abs_ms": float(np.abs(errors_ms).max()),
    }


def bench_fit(seconds: float, seeds: int, drift_ppm: float) -> dict:
    rows = []
    for seed in range(seeds):
        pairs = synthetic_pairs(seconds, drift_ppm=drift_ppm, seed=seed)
        fit = ClockFit()
        t0 = time.perf_counter()
        envelope = np.array(
            [fit.update(int(u), int(r)) for u, r in zip(pairs.t_us, pairs.rx_ns, strict=True)]
        )
        per_update_us = (time.perf_counter() - t0) / len(envelope) * 1e6
        baseline = least_squares_online(pairs.t_us, pairs.rx_ns)
        keep = slice(int(WARMUP_S * RATE_HZ), None)
        delay = (pairs.rx_ns - pairs.send_ns)[keep] / 1e6
        rows.append(
            {
                "seed": seed,
                "frames": len(envelope),
                "receive_delay_ms": {
                    "mean": float(delay.mean()),
                    "p99": float(np.percentile(delay, 99)),
                    "max": float(delay.max()),
                },
                "lower_envelope": summarise((envelope - pairs.send_ns)[keep] / 1e6),
                "least_squares": summarise((baseline - pairs.send_ns)[keep] / 1e6),
                "fitted_drift_ppm": fit.snapshot().drift_ppm,
                "update_us": per_update_us,
            }
        )
    return {"seconds": seconds, "drift_ppm": drift_ppm, "warmup_s": WARMUP_S, "seeds": rows}


def simulator_process(conn, drift_ppm: float) -> None:
    """The board in its own process, as the real one is its own device: report the port,
    then on request stop producing and send back what it sent."""
    with PtyBoard(drift_ppm=drift_ppm, seed=0, keep_log=True) as sim:
        conn.send(sim.port)
        conn.recv()
        sim.stall(600_000)
        end = time.monotonic() + 2.0
        while not sim.idle and time.monotonic() < end:
            time.sleep(0.01)
        conn.send(
            {
                "capture_ns": [e.capture_ns for e in sim.log],
                "first_seq": sim.log[0].frame.seq,
                "frames_sent": sim.frames_sent,
                "bytes_written": sim.bytes_written,
                "overflow_bytes": sim.overflow_bytes,
            }
        )
        conn.recv()


def bench_stream(seconds: float, drift_ppm: float) -> dict:
    clock = MonotonicClock()
    received: list[tuple[int, int, int]] = []
    context = multiprocessing.get_context("spawn")
    conn, child_conn = context.Pipe()
    child = context.Process(target=simulator_process, args=(child_conn, drift_ppm))
    child.start()
    board = ArduinoBoard(conn.recv(), clock=clock)
    board.connect()
    board.subscribe(lambda s: received.append((s.payload.seq, s.log_time_ns, s.publish_time_ns)))
    cpu0, wall0 = time.process_time(), time.monotonic()
    faults = []
    while time.monotonic() < wall0 + seconds:
        time.sleep(0.5)
        if board.fault is not None and (not faults or faults[-1] is not board.fault):
            faults.append(board.fault)  # counted, and the stream goes on
    cpu = time.process_time() - cpu0
    conn.send("stop")
    sent = conn.recv()
    end = time.monotonic() + 2.0
    while board.counters.bytes_read < sent["bytes_written"] and time.monotonic() < end:
        time.sleep(0.01)
    board.close()
    conn.send("bye")
    child.join(5)
    stats = board.counters
    # seq wraps every 7.3 min: line both sides up by unwrapping
    seq = np.array([r[0] for r in received], dtype=np.int64)
    seq = seq + np.concatenate([[0], np.cumsum(np.diff(seq) < 0)]) * 65536
    sent_capture = np.array(sent["capture_ns"])
    capture = sent_capture[seq - sent["first_seq"]] + clock.to_session_ns(0)  # → session
    log_ns = np.array([r[1] for r in received])
    rx_ns = np.array([r[2] for r in received])
    keep = slice(int(WARMUP_S * RATE_HZ), None)
    delay = (rx_ns - capture)[keep] / 1e6
    return {
        "seconds": seconds,
        "drift_ppm": drift_ppm,
        "frames_sent_by_simulator": sent["frames_sent"],
        "frames_accepted": stats.frames_ok,
        "frames_lost": stats.frames_lost,
        "frames_never_seen": sent["frames_sent"] - stats.frames_ok,
        "bad_frames": stats.bad_frames,
        "overflow_bytes": sent["overflow_bytes"],
        "stalls": stats.stalls,
        "faults": [str(f) for f in faults],
        "receive_delay_ms": {
            "p50": float(np.percentile(delay, 50)),
            "p99": float(np.percentile(delay, 99)),
            "max": float(delay.max()),
        },
        "capture_time_error": summarise((log_ns - capture)[keep] / 1e6),
        "fitted_drift_ppm": board.clock_fit.snapshot().drift_ppm,
        "host_process_cpu_percent": 100.0 * cpu / seconds,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=600.0, help="real-time stream (b)")
    parser.add_argument("--fit-seconds", type=float, default=300.0, help="synthetic (a)")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--drift-ppm", type=float, default=3000.0)
    parser.add_argument("--skip-stream", action="store_true")
    args = parser.parse_args()

    fit = bench_fit(args.fit_seconds, args.seeds, args.drift_ppm)
    print(f"(a) clock fit, {args.fit_seconds:g} s at {args.drift_ppm:g} ppm, after 10 s")
    print(f"{'seed':>4} {'envelope std/max ms':>20} {'least sq. std/max/mean ms':>27}")
    for r in fit["seeds"]:
        e, b = r["lower_envelope"], r["least_squares"]
        print(
            f"{r['seed']:>4} {e['std_ms']:>10.4f} {e['max_abs_ms']:>8.3f} "
            f"{b['std_ms']:>10.3f} {b['max_abs_ms']:>7.2f} {b['mean_ms']:>7.2f}"
        )
    result = {"machine": machine(), "clock_fit": fit}
    if not args.skip_stream:
        stream = bench_stream(args.seconds, args.drift_ppm)
        result["stream"] = stream
        print(f"(b) {args.seconds:g} s through the pty")
        for key, value in stream.items():
            print(f"  {key}: {value}")
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "board.json").write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
