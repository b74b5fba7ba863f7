"""Fuzz the two parsers that read bytes from outside: the board's frames and trial files.

    .venv/bin/python bench/fuzz_parsers.py                    # 10^6 board inputs, 10^4 files
    .venv/bin/python bench/fuzz_parsers.py --board 20000 --files 300 --atheris 20000   # CI
    .venv/bin/python bench/fuzz_parsers.py --atheris 1000000  # coverage-guided (atheris)

What it checks, and counts:

- **board frames** (`rig.board.protocol`: the `Deframer`, COBS, CRC-32, `parse`): seeded
  random inputs, each either random bytes or a stream of valid frames (samples, HELLO,
  STATUS, commands) damaged the way a serial line damages them — bit flips, bytes
  dropped, inserted or overwritten, truncation, a burst, splices. The pipeline may raise
  only `FrameError` (its documented type); anything else is a *crash*. A frame it accepts
  that is not one of the frames sent is a *corrupt frame accepted*.
- **trial files** (`acquisition.reader.TrialFile`, `TrialFile.messages`,
  `acquisition.integrity.check_file`): a small recorded trial file, damaged the same way
  at random places. The reader may raise only `RecordingError`; `check_file` never
  raises; a damaged file that `check_file` passes (without the journal's sha256, on
  MCAP's CRCs alone) is a *corrupt file accepted*; with the journal's sha256 none may be.
- **atheris** (`--atheris N`): the board pipeline under libFuzzer's coverage-guided
  mutation, N runs in a child process (libFuzzer ends its process itself). Any exception
  but `FrameError` is a crash. The input is also an XOR mask over one valid frame, and a
  frame accepted from it that is not the original is counted: unlike line noise, a
  coverage-guided fuzzer sees the CRC comparison and steers towards passing it (it built
  CRC-16 collisions, 54 in 10^6 runs, before protocol 2 moved to a CRC-32).

It exits 1 if anything crashed, or if any damaged frame or file was accepted,
and prints one line per target with the counts and the rate.
"""

import argparse
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rig.board import protocol as wire  # noqa: E402


def sample_frames(rng: random.Random, n: int) -> list[bytes]:
    """`n` valid board → host payloads of every kind, with random field values."""
    out = []
    for _ in range(n):
        kind = rng.random()
        if kind < 0.7:
            flags = rng.randrange(128)
            imu = tuple(
                (0,) * 6 if flags & bit else tuple(rng.randrange(-32768, 32768) for _ in range(6))
                for bit in wire.FLAG_IMU_FAILED
            )  # a failed IMU's counts are zeros, as the firmware sends them
            frame = wire.SampleFrame(
                flags,
                rng.randrange(65536),
                rng.randrange(2**32),
                imu,
                tuple(rng.randrange(1024) for _ in range(3)),
                rng.randrange(-(2**23), 2**23) if rng.random() < 0.5 else None,
            )
            out.append(wire.pack_sample(frame))
        elif kind < 0.8:
            hello = wire.Hello(
                rng.randrange(65536), rng.randrange(2**32), 1, (1, 0, rng.randrange(256)),
                rng.randrange(2**32), rng.randrange(100, 60000) / 100, rng.randrange(8),
                rng.randrange(8), rng.randrange(4),
            )  # fmt: skip
            out.append(wire.pack_hello(hello))
        elif kind < 0.9:
            status = wire.Status(
                rng.randrange(65536), rng.randrange(2**32),
                tuple(rng.randrange(65536) for _ in range(3)), rng.randrange(65536),
                rng.randrange(65536), rng.randrange(65536), rng.randrange(65536),
                rng.randrange(4), rng.randrange(8),
            )  # fmt: skip
            out.append(wire.pack_status(status))
        else:
            out.append(wire.pack_command(rng.choice((wire.SET_OUTPUTS, wire.HELLO_REQUEST)), 3))
    return out


def damage(rng: random.Random, data: bytes) -> bytes:
    """`data` as a serial line might deliver it: one to several faults at random places."""
    b = bytearray(data)
    for _ in range(rng.choice((1, 1, 1, 2, 3, 5))):
        if not b:
            break
        op = rng.randrange(7)
        i = rng.randrange(len(b))
        if op == 0:  # a bit flip
            b[i] ^= 1 << rng.randrange(8)
        elif op == 1:  # a byte lost (UART overrun)
            del b[i]
        elif op == 2:  # a byte that was not sent
            b.insert(i, rng.randrange(256))
        elif op == 3:  # a byte overwritten
            b[i] = rng.randrange(256)
        elif op == 4:  # a burst of up to 16 bits
            for j in range(i, min(len(b), i + 2)):
                b[j] ^= rng.randrange(1, 256)
        elif op == 5:  # the line cut off
            del b[i:]
        else:  # a run of bytes from elsewhere in the stream
            j = rng.randrange(len(b))
            b[i:i] = b[j : j + rng.randrange(1, 12)]
    return bytes(b)


def decode_stream(data: bytes, chunking: random.Random | None = None) -> list[bytes]:
    """Every payload the host would accept from `data`, fed in random pieces."""
    deframer = wire.Deframer()
    pieces, i = [], 0
    while i < len(data):
        step = chunking.randrange(1, 80) if chunking else len(data)
        pieces.append(data[i : i + step])
        i += step
    accepted = []
    for piece in pieces:
        for chunk in deframer.feed(piece):
            try:
                payload = wire.decode(chunk)
                if payload[0] in (wire.SET_OUTPUTS, wire.HELLO_REQUEST):
                    wire.parse_command(payload)
                else:
                    wire.parse(payload)
            except wire.FrameError:
                continue
            accepted.append(payload)
    return accepted


def fuzz_board(n: int, seed: int) -> dict:
    rng = random.Random(seed)
    crashes, corrupt, accepted_random, frames_sent = 0, 0, 0, 0
    first: str | None = None
    for k in range(n):
        if k % 10 == 0:  # random bytes, with delimiters sprinkled in
            data = bytes(rng.choice((0, rng.randrange(256))) for _ in range(rng.randrange(1, 120)))
            sent: set[bytes] = set()
        else:
            payloads = sample_frames(rng, rng.randrange(1, 4))
            frames_sent += len(payloads)
            sent = set(payloads)
            data = damage(rng, b"".join(wire.encode(p) for p in payloads))
        try:
            accepted = decode_stream(data, rng)
        except Exception as e:  # noqa: BLE001 - what this bench counts
            crashes += 1
            first = first or f"{type(e).__name__}: {e} on {data.hex()}"
            continue
        if k % 10 == 0:
            accepted_random += len(accepted)
        else:
            bad = [p for p in accepted if p not in sent]
            corrupt += len(bad)
            if bad and first is None:
                first = f"accepted a corrupt frame {bad[0].hex()} from {data.hex()}"
    return {
        "inputs": n,
        "frames sent": frames_sent,
        "crashes": crashes,
        "corrupt frames accepted": corrupt,
        "random chunks accepted": accepted_random,
        "first problem": first,
    }


def trial_file(folder: Path) -> Path:
    """A small finished trial file, written by the suite's own recorder."""
    from acquisition import TrialRecorder, events_channel
    from acquisition.channels import ChannelSpec
    from rig.samples import Sample

    path = folder / "trial-0001.mcap"
    board = ChannelSpec(
        topic="/board",
        schema_name="rig.Test",
        schema_encoding="jsonschema",
        schema_data=b"{}",
        message_encoding="json",
        metadata={"rate_hz": "150"},
        encode=lambda payload, t: payload,
    )
    with TrialRecorder(path, [board, events_channel()], {"trial": "1"}, chunk_size=2048) as rec:
        for i in range(300):
            rec.put(Sample("/board", i * 6_666_667, i * 6_666_667, b'{"seq": %d}' % i))
        rec.finish({"status": "complete"})
    return path


def fuzz_files(n: int, seed: int) -> dict:
    from acquisition.integrity import check_file, file_sha256
    from acquisition.reader import TrialFile
    from rig.errors import RecordingError

    rng = random.Random(seed)
    crashes = accepted = journal_accepted = readable = 0
    first = None
    with tempfile.TemporaryDirectory(prefix="rig-fuzz-", dir=_fast_tmp()) as tmp:
        original = trial_file(Path(tmp)).read_bytes()
        true_sha = file_sha256(Path(tmp) / "trial-0001.mcap")
        path = Path(tmp) / "damaged.mcap"
        for _ in range(n):
            data = damage(rng, original)
            if data == original:
                continue
            path.write_bytes(data)
            try:
                check = check_file(path)
                with_journal = check_file(path, true_sha)
            except Exception as e:  # noqa: BLE001 - what this bench counts
                crashes += 1
                first = first or f"check_file raised {type(e).__name__}: {e}"
                continue
            accepted += check.intact
            journal_accepted += with_journal.intact
            if check.intact and first is None:
                first = f"a damaged file passed its CRCs ({len(data)} of {len(original)} bytes)"
            try:
                sum(1 for _ in TrialFile(path).messages())
                readable += 1
            except RecordingError:
                pass
            except Exception as e:  # noqa: BLE001 - what this bench counts
                crashes += 1
                first = first or f"the reader raised {type(e).__name__}: {e}"
    return {
        "inputs": n,
        "crashes": crashes,
        "corrupt files accepted (CRCs only)": accepted,
        "corrupt files accepted (journal sha256)": journal_accepted,
        "damaged files the reader still reads": readable,
        "first problem": first,
    }


def _fast_tmp() -> str | None:
    return "/dev/shm" if os.path.isdir("/dev/shm") and os.access("/dev/shm", os.W_OK) else None


def fuzz_atheris(runs: int, seed: int) -> dict:
    """Run the coverage-guided fuzzer in a child process (libFuzzer ends its process)."""
    with tempfile.TemporaryDirectory(prefix="rig-fuzz-") as tmp:
        accepted = Path(tmp) / "accepted.txt"
        start = time.perf_counter()
        child = subprocess.run(
            [sys.executable, __file__, "--atheris-child", str(runs), "--seed", str(seed),
             "--accepted", str(accepted)],
            capture_output=True, text=True,
        )  # fmt: skip
        seconds = time.perf_counter() - start
        found = accepted.read_text().splitlines() if accepted.exists() else []
    done = f"Done {runs} runs" in child.stderr
    crash = child.stderr[child.stderr.find("=== Uncaught") :][:600] if not done else ""
    return {
        "runs": runs if done else None,
        "crashes": 0 if done and child.returncode == 0 else 1,
        "corrupt frames accepted": len(found),
        "seconds": round(seconds, 1),
        "first problem": crash or (found[0] if found else None),
    }


def _atheris_child(runs: int, seed: int, accepted: Path) -> None:
    import atheris

    from rig.board import cobs, protocol

    # the decoder was imported before atheris: instrument its functions for coverage
    for module in (cobs, protocol):
        for name in dir(module):
            obj = getattr(module, name)
            if callable(obj) and getattr(obj, "__module__", None) in (cobs.__name__, wire.__name__):
                if isinstance(obj, type):
                    for attr, fn in vars(obj).items():
                        if callable(fn) and hasattr(fn, "__code__"):
                            setattr(obj, attr, atheris.instrument_func(fn))
                elif hasattr(obj, "__code__"):
                    setattr(module, name, atheris.instrument_func(obj))

    corpus = sample_frames(random.Random(seed), 64)

    def one_input(data: bytes) -> None:
        if not data:
            return
        decode_stream(data)  # the input itself as a stream: FrameError only, caught inside
        original = corpus[data[0] % len(corpus)]
        clean = protocol.encode(original)
        damaged = bytearray(clean)
        # the rest of the input is XORed onto one encoded frame: the fuzzer mutates that
        for i, x in enumerate(data[1:]):
            damaged[i % len(damaged)] ^= x
        if bytes(damaged) == clean:
            return
        for payload in decode_stream(bytes(damaged)):
            if payload != original:  # a CRC collision it built: kept, counted by the parent
                with open(accepted, "a") as f:
                    f.write(f"{payload.hex()} {damaged.hex()}\n")

    artifacts = tempfile.mkdtemp(prefix="rig-fuzz-crash-")
    atheris.Setup(
        [
            sys.argv[0],
            f"-runs={runs}",
            f"-seed={seed}",
            "-max_len=256",
            "-print_final_stats=1",
            f"-artifact_prefix={artifacts}/",
        ],
        one_input,
    )
    atheris.Fuzz()  # libFuzzer exits the process itself: 0 when every run passed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--board", type=int, default=1_000_000, help="board inputs")
    parser.add_argument("--files", type=int, default=10_000, help="damaged trial files")
    parser.add_argument("--atheris", type=int, default=0, help="coverage-guided runs (0: none)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--atheris-child", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--accepted", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.atheris_child:
        _atheris_child(args.atheris_child, args.seed, args.accepted)  # does not return
    failed = False
    for name, run, n in (
        ("board frames", fuzz_board, args.board),
        ("trial files", fuzz_files, args.files),
    ):
        if not n:
            continue
        start = time.perf_counter()
        result = run(n, args.seed)
        seconds = time.perf_counter() - start
        shown = ", ".join(f"{k} {v}" for k, v in result.items() if k != "first problem")
        print(f"{name}: {shown}; {seconds:.1f} s ({n / seconds:,.0f} inputs/s)", flush=True)
        bad = result["crashes"] or any(v for k, v in result.items() if k.startswith("corrupt"))
        if bad:
            print(f"  first problem: {result['first problem']}")
            failed = True
        elif result.get("first problem"):
            print(f"  note: {result['first problem']}")
    if args.atheris:
        result = fuzz_atheris(args.atheris, args.seed)
        shown = ", ".join(f"{k} {v}" for k, v in result.items() if k != "first problem")
        print(f"atheris, board frames: {shown}", flush=True)
        if result["first problem"]:
            print(f"  first: {result['first problem']}")
        failed |= bool(result["crashes"] or result["corrupt frames accepted"])
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
