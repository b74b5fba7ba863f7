"""The board's frame decoder under property-based fuzzing (hypothesis).

What the decoder promises: any bytes at all raise nothing but `FrameError` (or give
frames); a frame sent intact comes out as it went in, however the stream is cut into
reads; and damage the CRC-32 is proven to catch (up to four flipped bits in a frame's
payload and CRC: its Hamming distance is 5 at these lengths) is always refused.
`bench/fuzz_parsers.py` runs the same at 10^6 inputs and under atheris.
"""

import contextlib

from hypothesis import given, settings
from hypothesis import strategies as st

from rig.board import protocol as wire

i16 = st.integers(-32768, 32767)


def _as_sent(frame: wire.SampleFrame) -> wire.SampleFrame:
    """The firmware zeroes a failed IMU's counts."""
    imu = tuple(
        (0,) * 6 if frame.flags & bit else row
        for bit, row in zip(wire.FLAG_IMU_FAILED, frame.imu, strict=True)
    )
    return wire.SampleFrame(frame.flags, frame.seq, frame.t_us, imu, frame.adc, frame.loadcell)


samples = st.builds(
    wire.SampleFrame,
    st.integers(0, 127),
    st.integers(0, 65535),
    st.integers(0, 2**32 - 1),
    st.tuples(*[st.tuples(*[i16] * 6)] * 3),
    st.tuples(*[st.integers(0, 1023)] * 3),
    st.none() | st.integers(-(2**23), 2**23 - 1),
).map(_as_sent)
statuses = st.builds(
    wire.Status,
    st.integers(0, 65535),
    st.integers(0, 2**32 - 1),
    st.tuples(*[st.integers(0, 65535)] * 3),
    *[st.integers(0, 65535)] * 4,
    st.integers(0, 3),
    st.integers(0, 7),
)
frames = samples | statuses


def _payload(frame) -> bytes:
    return (
        wire.pack_sample(frame) if isinstance(frame, wire.SampleFrame) else wire.pack_status(frame)
    )


def _accept(data: bytes, cuts: list[int] = ()) -> list:
    """Every frame the host takes from `data`, read in pieces cut at `cuts`."""
    deframer, out, start = wire.Deframer(), [], 0
    for cut in sorted(set(c % (len(data) + 1) for c in cuts)) + [len(data)]:
        for chunk in deframer.feed(data[start:cut]):
            try:
                out.append(wire.parse(wire.decode(chunk)))
            except wire.FrameError:
                continue
        start = max(start, cut)
    return out


@given(st.lists(frames, min_size=1, max_size=4), st.lists(st.integers(0, 400), max_size=6))
@settings(max_examples=200, deadline=None)
def test_frames_come_out_as_they_went_in_however_the_stream_is_cut(sent, cuts):
    stream = b"".join(wire.encode(_payload(f)) for f in sent)
    assert _accept(stream, cuts) == sent


@given(st.binary(max_size=300), st.lists(st.integers(0, 300), max_size=4))
@settings(max_examples=400, deadline=None)
def test_any_bytes_raise_nothing_but_frame_errors(data, cuts):
    for frame in _accept(data, cuts):  # whatever passes is a well-formed frame
        assert isinstance(frame, wire.SampleFrame | wire.Hello | wire.Status)
    with contextlib.suppress(wire.FrameError):  # one chunk straight to the decoder
        wire.parse(wire.decode(data.replace(b"\x00", b"\x01") or b"\x01"))


@given(frames, st.lists(st.integers(0, 10_000), min_size=1, max_size=4, unique=True))
@settings(max_examples=300, deadline=None)
def test_up_to_four_flipped_bits_are_always_refused(frame, bits):
    payload = _payload(frame)
    data = bytearray(payload + wire.CRC_FORMAT.pack(wire.crc32(payload)))
    flips = {b % (8 * len(data)) for b in bits}
    for bit in flips:
        data[bit // 8] ^= 1 << (bit % 8)
    damaged = wire.cobs_encode(bytes(data)) + b"\x00"
    assert _accept(damaged) == []


@given(
    frames, st.integers(0, 10_000), st.integers(0, 255), st.sampled_from(["flip", "drop", "set"])
)
@settings(max_examples=300, deadline=None)
def test_one_damaged_byte_on_the_wire_never_gives_another_frame(frame, at, value, how):
    sent = wire.encode(_payload(frame))
    wire_bytes = bytearray(sent)
    i = at % len(wire_bytes)
    if how == "flip":
        wire_bytes[i] ^= 1 << (value % 8)
    elif how == "drop":
        del wire_bytes[i]
    else:
        wire_bytes[i] = value
    assert _accept(bytes(wire_bytes)) in ([], [frame])
