"""The memory the render process shares: frames by job id, and small messages in order."""

import os

from rig.sim.twins.frame_ring import FAILED, OK, SLOTS, FrameRing, MessageRing, shared_file


def _rings():
    fd = shared_file(MessageRing.SIZE + 16)
    writer, reader = MessageRing(fd), MessageRing(fd)  # the two ends, as in two processes
    os.close(fd)
    return writer, reader


def test_messages_come_out_whole_and_in_order_across_the_end_of_the_ring():
    writer, reader = _rings()
    sizes = [3, 70_000, 1, 250_000, 17, 90_000]  # uneven, so the end falls mid-message
    sent = []
    try:
        for k in range(120):  # about 9 MB through a 1 MB ring
            payload = bytes([k % 251]) * sizes[k % len(sizes)]
            assert writer.room(len(payload))
            writer.put(payload)
            sent.append(payload)
            if k % 3 == 2:  # the reader falls behind by up to three messages
                while (got := reader.get()) is not None:
                    assert got == sent.pop(0)
        while (got := reader.get()) is not None:
            assert got == sent.pop(0)
        assert sent == []
        assert reader.get() is None
    finally:
        writer.close()
        reader.close()


def test_a_full_ring_says_so_until_the_reader_takes_its_messages():
    writer, reader = _rings()
    try:
        payload = b"x" * 200_000
        put = 0
        while writer.room(len(payload)):
            writer.put(payload)
            put += 1
        assert 2 <= put <= 5  # 1 MB: room is counted with the end's waste at its worst
        assert reader.get() == payload
        assert writer.room(len(payload))
    finally:
        writer.close()
        reader.close()


def test_a_slot_holds_its_job_until_a_later_job_is_written_into_it():
    fd = shared_file(FrameRing.SIZE)
    maker, session = FrameRing(fd, create=True), FrameRing(fd, create=False)
    os.close(fd)
    try:
        assert session.read(0, 0) is None  # nothing made yet: not an empty job 0
        maker.write(0, 0, b"frame 0")
        maker.write(SLOTS - 1, 1, b"boom", FAILED)
        assert session.read(0, 0) == (b"frame 0", OK)
        assert session.read(SLOTS - 1, 1) == (b"boom", FAILED)
        assert session.read(1, 2) is None
        maker.write(0, 7, b"frame 7")  # the slot given to a later job
        assert session.read(0, 0) is None
        assert session.read(0, 7) == (b"frame 7", OK)
        maker.write(3, 3, b"\xff" * (5 << 20))  # too big for a slot: an error that says so
        data, status = session.read(3, 3)
        assert status == FAILED and b"does not fit" in data
    finally:
        maker.close()
        session.close()


_READER = """
import sys, zlib
from rig.sim.twins.frame_ring import MessageRing
ring, count, bad = MessageRing(int(sys.argv[1])), int(sys.argv[2]), 0
for _ in range(count):
    while (got := ring.get()) is None:
        pass
    bad += zlib.crc32(got[:-4]) != int.from_bytes(got[-4:], "little")
print(bad)
"""


def test_a_reader_in_another_process_never_sees_a_message_half_written():
    # the positions were once stored with struct.pack_into, which clears the bytes before
    # it writes them: a reader racing the writer saw a position of 0, took stale bytes
    # for a message, and the render process died (about one session in two)
    import random
    import subprocess
    import sys
    import zlib

    count = 100_000
    fd = shared_file(MessageRing.SIZE + 16)
    writer = MessageRing(fd)
    reader = subprocess.Popen(
        [sys.executable, "-c", _READER, str(fd), str(count)],
        pass_fds=(fd,),
        stdout=subprocess.PIPE,
        text=True,
    )
    os.close(fd)
    sizes = random.Random(1)
    try:
        for _ in range(count):
            body = os.urandom(sizes.choice([7, 50, 300, 301, 1200]))
            payload = body + zlib.crc32(body).to_bytes(4, "little")
            while not writer.room(len(payload)):
                pass
            writer.put(payload)
        out, _ = reader.communicate(timeout=120)
    finally:
        reader.kill()
        writer.close()
    assert out.strip() == "0"
