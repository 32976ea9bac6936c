"""Consistent Overhead Byte Stuffing (COBS), the serial framing of ICD section 4.

``encode`` never emits a zero byte; the caller appends the 0x00 delimiter.
"""

from __future__ import annotations

from .errors import FramingError


def encode(data: bytes) -> bytes:
    """COBS-encode ``data``; the result holds no 0x00 and is at most
    ``len(data) + 1 + len(data) // 254`` bytes long."""
    out = bytearray()
    block = bytearray()
    for byte in data:
        if byte == 0:
            out.append(len(block) + 1)
            out += block
            block.clear()
        else:
            block.append(byte)
            if len(block) == 254:
                out.append(255)
                out += block
                block.clear()
    out.append(len(block) + 1)
    out += block
    return bytes(out)


def decode(data: bytes, where: str = "serial") -> bytes:
    """Decode one COBS frame (without its 0x00 delimiter).

    Raises :class:`FramingError` on a zero byte inside the frame or a code
    byte that points past the end.
    """
    out = bytearray()
    i = 0
    n = len(data)
    if n == 0:
        raise FramingError("empty COBS frame", where)
    while i < n:
        code = data[i]
        if code == 0:
            raise FramingError(f"zero byte inside COBS frame at offset {i}", where)
        end = i + code
        if end > n:
            raise FramingError(
                f"COBS code {code} at offset {i} points past the frame end ({n} bytes)", where
            )
        block = data[i + 1 : end]
        if 0 in block:
            raise FramingError(f"zero byte inside COBS frame after offset {i}", where)
        out += block
        i = end
        if code < 255 and i < n:
            out.append(0)
    return bytes(out)
