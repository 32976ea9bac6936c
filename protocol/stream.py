"""A serial stream decoder: arbitrary byte chunks in, messages and errors out.

Framing is kept apart from I/O (as pyserial's ``Packetizer``): the transport
reads whatever bytes arrived and hands them to :meth:`StreamDecoder.feed`.

* Frames end at 0x00. Bytes that do not form a valid frame are reported as
  one error and discarded up to the next 0x00, so one bad frame never costs
  more than itself, and a good neighbour is never lost.
* Memory is bounded: the buffer never holds more than one maximum encoded
  frame (13 bytes); a garbage stream without a zero byte is reported once
  and then dropped byte by byte until the next 0x00.
* Empty frames (two 0x00 in a row) are ignored: senders may send a lone
  0x00 to flush the line.
"""

from __future__ import annotations

from . import cobs
from .errors import FramingError, ProtocolError
from .fastpath import decode_payload
from .messages import Message
from .serialframe import MAX_ENCODED_SIZE


class StreamDecoder:
    """Incremental decoder of a serial byte stream (ICD section 4).

    ``where`` prefixes every error (for example the port name). ``offset``
    is the number of bytes consumed so far; each error notes the stream
    offset at which its frame ended.
    """

    def __init__(self, where: str = "serial") -> None:
        self.where = where
        self.offset = 0
        self._buffer = bytearray()
        self._overflowed = False
        self.frames_ok = 0
        self.frames_bad = 0
        self.bytes_discarded = 0

    @property
    def buffered(self) -> int:
        """Bytes currently held waiting for a delimiter (never above 13)."""
        return len(self._buffer)

    def feed(self, data: bytes) -> list[Message | ProtocolError]:
        """Consume ``data``; return the messages and errors it completed, in order."""
        out: list[Message | ProtocolError] = []
        start = 0
        n = len(data)
        while start < n:
            zero = data.find(b"\x00", start)
            if zero < 0:
                self._append(data[start:], out)
                self.offset += n - start
                break
            self._append(data[start:zero], out)
            self.offset += zero + 1 - start
            start = zero + 1
            self._end_frame(out)
        return out

    def _append(self, chunk: bytes, out: list[Message | ProtocolError]) -> None:
        if self._overflowed:
            self.bytes_discarded += len(chunk)
            return
        room = MAX_ENCODED_SIZE - len(self._buffer)
        if len(chunk) <= room:
            self._buffer += chunk
            return
        self._overflowed = True
        self.frames_bad += 1
        self.bytes_discarded += len(self._buffer) + len(chunk)
        self._buffer.clear()
        out.append(
            FramingError(
                f"no 0x00 delimiter within {MAX_ENCODED_SIZE} bytes (longest frame); "
                f"discarding up to the next 0x00 (stream offset {self.offset})",
                self.where,
            )
        )

    def _end_frame(self, out: list[Message | ProtocolError]) -> None:
        if self._overflowed:
            self._overflowed = False
            self._buffer.clear()
            return
        if not self._buffer:
            return
        frame = bytes(self._buffer)
        self._buffer.clear()
        try:
            out.append(decode_payload(cobs.decode(frame, self.where)))
            self.frames_ok += 1
        except ProtocolError as err:
            self.frames_bad += 1
            self.bytes_discarded += len(frame) + 1
            out.append(err)
