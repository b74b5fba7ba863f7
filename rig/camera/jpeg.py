"""JPEG byte checks and the one repair made to camera frames: the standard Huffman tables.

Many UVC webcams send "MJPEG" frames without a DHT segment, relying on the tables of
ITU-T T.81 Annex K.3 that the AVI MJPEG convention makes implicit. Decoders outside
video players refuse such frames, so the standard tables are inserted before the first
scan: a byte copy, the entropy-coded data is untouched.
"""

SOI = b"\xff\xd8"
EOI = b"\xff\xd9"
_DHT, _SOS, _EOI_MARKER = 0xC4, 0xDA, 0xD9
# markers without a length field: TEM, RST0–7 (SOI is consumed before the loop)
_STANDALONE = {0x01, *range(0xD0, 0xD8)}
# cameras may pad a frame after EOI; look for it only near the end
_EOI_SEARCH_BYTES = 4096


def _table(table_class_id: int, counts: list[int], values: bytes) -> bytes:
    if sum(counts) != len(values) or len(counts) != 16:
        raise ValueError("a Huffman table needs 16 code counts that add up to its values")
    return bytes([table_class_id, *counts]) + values


_AC_LUMA = bytes.fromhex(
    "01020300041105122131410613516107227114328191a1082342b1c11552d1f0"
    "2433627282090a161718191a25262728292a3435363738393a434445464748494a"
    "535455565758595a636465666768696a737475767778797a838485868788898a"
    "92939495969798999aa2a3a4a5a6a7a8a9aab2b3b4b5b6b7b8b9bac2c3c4c5c6"
    "c7c8c9cad2d3d4d5d6d7d8d9dae1e2e3e4e5e6e7e8e9eaf1f2f3f4f5f6f7f8f9fa"
)
_AC_CHROMA = bytes.fromhex(
    "000102031104052131061241510761711322328108144291a1b1c109233352f0"
    "156272d10a162434e125f11718191a262728292a35363738393a434445464748"
    "494a535455565758595a636465666768696a737475767778797a828384858687"
    "88898a92939495969798999aa2a3a4a5a6a7a8a9aab2b3b4b5b6b7b8b9bac2c3"
    "c4c5c6c7c8c9cad2d3d4d5d6d7d8d9dae2e3e4e5e6e7e8e9eaf2f3f4f5f6f7f8f9fa"
)
_TABLES = b"".join(
    [
        _table(0x00, [0, 1, 5, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0], bytes(range(12))),
        _table(0x10, [0, 2, 1, 3, 3, 2, 4, 3, 5, 5, 4, 4, 0, 0, 1, 0x7D], _AC_LUMA),
        _table(0x01, [0, 3, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0], bytes(range(12))),
        _table(0x11, [0, 2, 1, 2, 4, 4, 3, 4, 7, 5, 4, 4, 0, 1, 2, 0x77], _AC_CHROMA),
    ]
)
STANDARD_DHT = b"\xff\xc4" + (len(_TABLES) + 2).to_bytes(2, "big") + _TABLES


def scan_offset(data: bytes) -> tuple[int, bool] | None:
    """Where the first scan (SOS) starts and whether a DHT came before it; None if not JPEG."""
    if not data.startswith(SOI):
        return None
    i, n, has_dht = 2, len(data), False
    while i + 1 < n:
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte before a marker
            i += 1
            continue
        if marker == _SOS:
            return i, has_dht
        if marker == _EOI_MARKER:
            return None
        if marker in _STANDALONE:
            i += 2
            continue
        if i + 3 >= n:
            return None
        has_dht |= marker == _DHT
        i += 2 + int.from_bytes(data[i + 2 : i + 4], "big")
    return None


def is_complete(data: bytes) -> bool:
    """Start of image, a scan, and an end of image near the end (padding allowed)."""
    if scan_offset(data) is None:
        return False
    return data.rfind(EOI, max(0, len(data) - _EOI_SEARCH_BYTES)) >= 0


def with_huffman_tables(data: bytes) -> tuple[bytes, bool]:
    """`data` itself if it defines its tables, else a copy with the standard DHT inserted.

    Returns the bytes and whether the tables were inserted. Raises ValueError if `data`
    is not a JPEG with a scan.
    """
    found = scan_offset(data)
    if found is None:
        raise ValueError("not a JPEG image (no SOI, or no scan before the end)")
    sos, has_dht = found
    if has_dht:
        return data, False
    return data[:sos] + STANDARD_DHT + data[sos:], True
