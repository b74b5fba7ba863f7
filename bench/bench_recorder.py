"""The trial recorder's ingest throughput against the raw mcap Writer, same messages.

One minute of the full rig stream is built in memory first (not timed): 9,000 `/board`
(150 Hz), 9,000 `/loadcell` (150 Hz), 9,000 `/sim/truth` (150 Hz), 6,000 `/arm/state`
(100 Hz), 1,800 `/camera/image` (30 fps, real 1280x720 JPEG bytes at quality 85, cycling
through 30 distinct rendered frames) and a few `/events`, each a `rig.samples.Sample`,
merged in arrival (publish time) order.

Two programs then write it to a real file in a temporary folder (same disk), alternating
baseline, recorder, baseline, recorder, ... for `--rounds` rounds (default 5: the
machine is shared and noisy, so both programs are measured in the same run):

* recorder - `acquisition.TrialRecorder(path, channels, metadata, compression,
  fsync_interval_s=1.0, block_when_full=True)`: `.start()`, `.put()` every sample from
  the main thread, `.finish(outcome)` (drain, finish, fsync, rename, fsync the folder,
  sha256 of the file).
* baseline - the minimal correct single-thread program with the plain `mcap` Writer:
  the same schemas and channels, each payload encoded by the same `ChannelSpec.encode`
  (pydantic `to_json`, foxglove `CompressedImage.encode`), `add_message`, `flush()` +
  `os.fsync` every second of wall time, `finish`, fsync, rename, fsync the folder.

It reports the median wall seconds, messages/s, MB/s (of encoded message data), "x real
time" (60 s of data / wall seconds) and the ratio recorder/baseline of throughput, for
compression zstd (the default), lz4 and none. Targets: the recorder ingests the full rig
stream at >= 50x real time and at >= 0.8 of the raw Writer's throughput.

Run from the repository root:

    .venv/bin/python bench/bench_recorder.py [--rounds 5] [--compression zstd lz4 none]

It prints a table and writes bench/results/recorder.json. `--frame-noise` sets the
sensor noise (grey levels, sigma) added to the rendered frames; the default 6 gives
frames of about 125 KiB, the size of a real camera's 1280x720 JPEG at quality 85 (the
simulator's own noiseless frames are about 28 KB). `--dir` picks the folder for the files.
"""

import argparse
import gc
import json
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from acquisition import TrialRecorder
from acquisition.channels import ChannelSpec, events_channel, image_channel, json_channel
from acquisition.recorder import LIBRARY, fsync_dir
from machine import machine  # bench/machine.py, beside this script
from rig.samples import ArmState, BoardReading, CameraFrame, Event, ForceReading, Sample, SimTruth
from rig.sim.twins.arm import SimArm
from rig.sim.twins.board import SimSensorBoard
from rig.sim.twins.camera import SimCamera
from rig.sim.twins.loadcell import SimLoadCell
from rig.sim.twins.truth import SimTruthStream

RESULTS = Path(__file__).resolve().parent / "results"
DURATION_S = 60
WIDTH, HEIGHT, JPEG_QUALITY, DISTINCT_FRAMES = 1280, 720, 85, 30
# Host arrival latency per topic (publish_time - log_time), as a real rig would show.
LATENCY_NS = {
    "/board": 2_000_000,
    "/loadcell": 1_000_000,
    "/sim/truth": 0,
    "/arm/state": 4_000_000,
    "/camera/image": 15_000_000,
    "/events": 0,
}
COMPRESSIONS = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}
METADATA = {"trial": "1", "protocol": "slip", "seed": "7", "bench": "bench_recorder"}
OUTCOME = {"status": "complete", "reason": "", "result": "slip", "duration_s": "60.000"}
TARGET_X_REALTIME = 50.0
TARGET_RATIO = 0.8


# --- the stream (not timed) ------------------------------------------------------------


def channels() -> list[ChannelSpec]:
    """The channels the runner registers for the simulated rig (channel_for_stream)."""
    return [
        json_channel(SimSensorBoard.topic, BoardReading, SimSensorBoard.features, 150),
        json_channel(SimLoadCell.topic, ForceReading, SimLoadCell.features, 150),
        image_channel(SimCamera.topic, SimCamera.features, 30),
        json_channel(SimArm.topic, ArmState, SimArm.features, 100),
        json_channel(SimTruthStream.topic, SimTruth, SimTruthStream.features, 150),
        events_channel(),
    ]


def render_frames(n: int, noise_sigma: float, rng: np.random.Generator) -> list[bytes]:
    """`n` distinct JPEGs: a red fruit at varying positions on a lit gradient, with noise."""
    column = np.linspace(200, 40, HEIGHT, dtype=np.float32)[:, None]
    base = np.repeat(column, WIDTH, axis=1)
    base = np.stack([base * 0.9, base, base * 1.05], axis=2)
    frames = []
    for i in range(n):
        img = np.clip(base, 0, 255).astype(np.uint8)
        phase = 2 * np.pi * i / n
        cx, cy = int(WIDTH / 2 + 180 * np.cos(phase)), int(HEIGHT / 2 + 90 * np.sin(phase))
        r = 140 + int(30 * np.sin(2 * phase))
        cv2.circle(img, (cx, cy), r, (20, 25, 170), -1, cv2.LINE_AA)
        cv2.circle(img, (cx - r // 3, cy - r // 3), r // 6, (190, 200, 245), -1, cv2.LINE_AA)
        if noise_sigma > 0:
            noisy = img.astype(np.float32) + rng.normal(0, noise_sigma, img.shape)
            img = np.clip(noisy, 0, 255).astype(np.uint8)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        assert ok
        frames.append(buf.tobytes())
    return frames


def build_stream(noise_sigma: float, seed: int = 1) -> tuple[list[Sample], dict]:
    rng = np.random.default_rng(seed)
    samples: list[Sample] = []

    def add(topic: str, t_ns: int, payload) -> None:
        samples.append(Sample(topic, t_ns, t_ns + LATENCY_NS[topic], payload))

    def times(rate_hz: int):
        return [round(i * 1e9 / rate_hz) for i in range(DURATION_S * rate_hz)]

    gravity = np.array([0.0, 0.0, 9.81])
    boot_us = 123_456_789
    for i, t in enumerate(times(150)):
        accel = np.round(gravity + rng.normal(0, 0.05, (3, 3)), 5).tolist()
        gyro = np.round(rng.normal(0, 0.01, (3, 3)), 6).tolist()
        add(
            "/board",
            t,
            BoardReading(
                seq=(i + 1) & 0xFFFF,
                device_time_us=(boot_us + t // 1000) % 2**32,
                accel=accel,
                gyro=gyro,
                ir=int(rng.integers(280, 320)),
                tension=int(rng.integers(40, 400)),
                tactile=int(rng.integers(300, 700)),
            ),
        )
        add("/loadcell", t, ForceReading(force_n=round(float(rng.normal(1.5, 0.3)), 5)))
        u = max(0.0, (t / 1e9 - 20.0) * 0.8)
        add(
            "/sim/truth",
            t,
            SimTruth(
                state="slip" if u > 0 else "no_slip",
                displacement_mm=round(u, 4),
                slip_speed_mm_s=round(0.8 if u > 0 else 0.0, 3),
                tension_n=round(float(rng.normal(1.5, 0.3)), 4),
                normal_force_n=round(float(rng.normal(4.0, 0.2)), 4),
                anchored=True,
                in_grasp=True,
            ),
        )
    for t in times(100):
        x = 350.0 - 0.5 * t / 1e9
        pose = [round(v, 4) for v in (x + float(rng.normal(0, 0.01)), 0.0, 250.0, 180, 0, 0)]
        commanded = [round(x, 4), 0.0, 250.0, 180.0, 0.0, 0.0]
        add("/arm/state", t, ArmState(pose=pose, commanded=commanded, state="moving"))
    jpegs = render_frames(DISTINCT_FRAMES, noise_sigma, rng)
    for i, t in enumerate(times(30)):
        add("/camera/image", t, CameraFrame(jpeg=jpegs[i % len(jpegs)], width=WIDTH, height=HEIGHT))
    for t_s, kind in ((0, "recording_started"), (0.01, "gripper_closed"), (1, "pull_started")):
        add("/events", int(t_s * 1e9), Event(kind=kind))
    for k in range(10):
        add("/events", int((5 + 5 * k) * 1e9), Event(kind="operator_note", detail={"k": k}))
    add("/events", 59_500_000_000, Event(kind="pull_finished"))
    add("/events", 59_990_000_000, Event(kind="recording_stopped"))
    samples.sort(key=lambda s: (s.publish_time_ns, s.log_time_ns))

    specs = {c.topic: c for c in channels()}
    board = next(s for s in samples if s.topic == "/board")
    counts: dict[str, int] = {}
    data_bytes = 0
    for s in samples:
        counts[s.topic] = counts.get(s.topic, 0) + 1
        data_bytes += len(specs[s.topic].encode(s.payload, s.log_time_ns))
    info = {
        "duration_s": DURATION_S,
        "messages": len(samples),
        "per_topic": counts,
        "message_data_bytes": data_bytes,
        "distinct_frames": len(jpegs),
        "frame_kib_mean": round(sum(map(len, jpegs)) / len(jpegs) / 1024, 1),
        "frame_noise_sigma": noise_sigma,
        "board_json_bytes": len(specs["/board"].encode(board.payload, board.log_time_ns)),
    }
    return samples, info


# --- the two programs (timed) ----------------------------------------------------------


def run_baseline(path: Path, samples: list[Sample], compression: str) -> dict:
    """The minimal correct single-thread writer: same channels, same encoding."""
    specs = channels()
    t0 = time.perf_counter()
    partial = path.with_name(path.name + ".partial")
    with open(partial, "xb") as f:
        w = Writer(f, chunk_size=1 << 20, compression=COMPRESSIONS[compression])
        w.start(profile="", library=LIBRARY)
        route = {}
        for s in specs:
            schema_id = w.register_schema(s.schema_name, s.schema_encoding, s.schema_data)
            cid = w.register_channel(s.topic, s.message_encoding, schema_id, s.metadata)
            route[s.topic] = [s.encode, cid, 0]
        w.add_metadata("trial", METADATA)
        w.flush()
        os.fsync(f.fileno())
        monotonic, fileno = time.monotonic, f.fileno()
        last_sync = monotonic()
        add = w.add_message
        for sample in samples:
            r = route[sample.topic]
            t = sample.log_time_ns
            add(
                channel_id=r[1],
                log_time=t,
                publish_time=sample.publish_time_ns,
                sequence=r[2],
                data=r[0](sample.payload, t),
            )
            r[2] += 1
            now = monotonic()
            if now - last_sync >= 1.0:
                w.flush()
                os.fsync(fileno)
                last_sync = now
        counts = {topic: r[2] for topic, r in route.items()}
        w.add_metadata(
            "outcome", {**OUTCOME, **{f"messages{k}": str(v) for k, v in counts.items()}}
        )
        w.finish()
        f.flush()
        os.fsync(fileno)
        size = f.tell()
    os.replace(partial, path)
    fsync_dir(path.parent)
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "bytes": size, "messages": sum(counts.values())}


def run_recorder(path: Path, samples: list[Sample], compression: str) -> dict:
    t0 = time.perf_counter()
    rec = TrialRecorder(
        path,
        channels(),
        metadata=METADATA,
        compression=compression,
        fsync_interval_s=1.0,
        block_when_full=True,
    ).start()
    put = rec.put
    for sample in samples:
        put(sample)
    t_put = time.perf_counter()
    stats = rec.finish(OUTCOME)
    wall = time.perf_counter() - t0
    dropped = sum(stats.dropped.values())
    assert dropped == 0, f"the recorder dropped {stats.dropped}"
    return {
        "wall_s": wall,
        "put_s": t_put - t0,
        "finish_s": wall - (t_put - t0),
        "bytes": stats.bytes,
        "messages": sum(stats.messages.values()),
    }


def check_file(path: Path, expected: int) -> None:
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    n = summary.statistics.message_count
    assert n == expected, f"{path.name}: {n} messages, expected {expected}"


# --- the report ------------------------------------------------------------------------


def summarise(runs: list[dict], info: dict) -> dict:
    wall = statistics.median(r["wall_s"] for r in runs)
    out = {
        "wall_s_median": round(wall, 4),
        "wall_s": [round(r["wall_s"], 4) for r in runs],
        "messages_per_s": round(info["messages"] / wall),
        "mb_per_s": round(info["message_data_bytes"] / wall / 1e6, 1),
        "x_realtime": round(info["duration_s"] / wall, 1),
        "file_mb": round(runs[0]["bytes"] / 1e6, 2),
    }
    if "put_s" in runs[0]:
        out["put_s_median"] = round(statistics.median(r["put_s"] for r in runs), 4)
        out["finish_s_median"] = round(statistics.median(r["finish_s"] for r in runs), 4)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rounds", type=int, default=5, help="runs of each program (default 5)")
    p.add_argument(
        "--compression",
        nargs="+",
        choices=list(COMPRESSIONS),
        default=list(COMPRESSIONS),
        help="compressions to measure (default: zstd lz4 none)",
    )
    p.add_argument("--frame-noise", type=float, default=6.0, help="frame noise sigma (6)")
    p.add_argument("--dir", type=Path, help="folder for the files (default: a temp folder)")
    args = p.parse_args(argv)
    if args.rounds < 1:
        p.error("--rounds must be at least 1")

    t = time.perf_counter()
    samples, info = build_stream(args.frame_noise)
    print(
        f"stream: {info['messages']} messages, {info['message_data_bytes'] / 1e6:.1f} MB of "
        f"message data, frames {info['frame_kib_mean']} KiB, board JSON "
        f"{info['board_json_bytes']} B (built in {time.perf_counter() - t:.1f} s, not timed)",
        flush=True,
    )

    parent = args.dir or Path(tempfile.gettempdir())
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="bench-recorder-", dir=parent))
    results = {}
    try:
        # untimed warm-up of both paths (imports, first-call caches)
        for name, fn in (("baseline", run_baseline), ("recorder", run_recorder)):
            warm = tmp / f"warm-{name}.mcap"
            fn(warm, samples[:2000], "zstd")
            warm.unlink()
        for compression in args.compression:
            runs = {"baseline": [], "recorder": []}
            for k in range(args.rounds):
                for name, fn in (("baseline", run_baseline), ("recorder", run_recorder)):
                    path = tmp / f"{compression}-{name}-{k}.mcap"
                    gc.collect()
                    r = fn(path, samples, compression)
                    if k == 0:
                        check_file(path, info["messages"])
                    path.unlink()
                    runs[name].append(r)
                    print(f"  {compression:4} {name}: {r['wall_s']:.3f} s", flush=True)
            base = summarise(runs["baseline"], info)
            rec = summarise(runs["recorder"], info)
            ratio = base["wall_s_median"] / rec["wall_s_median"]
            pairs = [
                b["wall_s"] / r["wall_s"]
                for b, r in zip(runs["baseline"], runs["recorder"], strict=True)
            ]
            results[compression] = {
                "baseline": base,
                "recorder": rec,
                "ratio_recorder_over_baseline": round(ratio, 3),
                "ratio_per_round": [round(x, 3) for x in pairs],
                "ratio_per_round_median": round(statistics.median(pairs), 3),
                "meets_x_realtime_target": rec["x_realtime"] >= TARGET_X_REALTIME,
                "meets_ratio_target": ratio >= TARGET_RATIO,
            }
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    header = (
        f"{'compr':5} {'program':9} {'median s':>8} {'msg/s':>8} {'MB/s':>7} "
        f"{'x real':>7} {'file MB':>8} {'rec/base':>8}"
    )
    print()
    print(header)
    print("-" * len(header))
    for compression, r in results.items():
        for name in ("baseline", "recorder"):
            s = r[name]
            ratio = f"{r['ratio_recorder_over_baseline']:.2f}" if name == "recorder" else ""
            print(
                f"{compression:5} {name:9} {s['wall_s_median']:8.3f} {s['messages_per_s']:8d} "
                f"{s['mb_per_s']:7.1f} {s['x_realtime']:6.1f}x {s['file_mb']:8.1f} {ratio:>8}"
            )
    print()
    for compression, r in results.items():
        rec = r["recorder"]
        print(
            f"{compression}: recorder {rec['x_realtime']:.1f}x real time "
            f"({'meets' if r['meets_x_realtime_target'] else 'MISSES'} >= "
            f"{TARGET_X_REALTIME:g}x), {r['ratio_recorder_over_baseline']:.2f} of the raw "
            f"Writer ({'meets' if r['meets_ratio_target'] else 'MISSES'} >= {TARGET_RATIO}); "
            f"per-round median {r['ratio_per_round_median']:.2f}; put loop "
            f"{rec['put_s_median']:.2f} s + finish {rec['finish_s_median']:.2f} s"
        )

    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / "recorder.json"
    record = {
        "benchmark": "bench_recorder",
        "machine": machine(),
        "args": {
            "rounds": args.rounds,
            "compression": args.compression,
            "frame_noise": args.frame_noise,
            "dir": str(parent),
        },
        "stream": info,
        "targets": {"x_realtime": TARGET_X_REALTIME, "ratio": TARGET_RATIO},
        "results": results,
    }
    out.write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
