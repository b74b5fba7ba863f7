"""Consistent Overhead Byte Stuffing: frames without 0x00 inside, so 0x00 can end them."""


class CobsError(ValueError):
    """The bytes are not a valid COBS encoding (damaged on the wire)."""


def cobs_encode(data: bytes) -> bytes:
    """Encode `data` so that it contains no 0x00; one byte of overhead per 254."""
    out = bytearray(b"\x00")
    code_at, code = 0, 1
    for byte in data:
        if byte:
            out.append(byte)
            code += 1
        if not byte or code == 0xFF:
            out[code_at] = code
            code_at, code = len(out), 1
            out.append(0)
    out[code_at] = code
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Decode one frame (without its delimiter); CobsError if it cannot be COBS."""
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        end = i + code
        if code == 0 or end > n:
            raise CobsError(f"COBS block at byte {i} runs past the frame's {n} bytes")
        block = data[i + 1 : end]
        if 0 in block:
            raise CobsError(f"0x00 inside the COBS block at byte {i}")
        out += block
        i = end
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)
