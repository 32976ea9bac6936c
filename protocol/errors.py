"""Errors raised by the protocol layer.

Every decoder in :mod:`protocol` raises only subclasses of :class:`ProtocolError`,
whatever bytes it is given. The tree::

    ProtocolError(ValueError)
     +-- WrongLength        a frame or payload of the wrong size
     +-- CrcMismatch        the crc in the frame is not the crc of its bytes
     +-- UnknownType        a serial payload whose type byte names no message
     +-- UnknownId          a CAN identifier that names no message of the ICD
     +-- FieldOutOfRange    a field whose value the ICD does not allow
     +-- FramingError       a serial frame that is not valid COBS, or too long

Each error says where it happened (``where``: transport, identifier or node,
field) so that a log line alone tells an engineer what went wrong.
"""

from __future__ import annotations


class ProtocolError(ValueError):
    """Root of every error that a decoder or encoder of :mod:`protocol` raises.

    ``where`` names the place (for example ``"can id 0x191"`` or
    ``"serial node 0x11"``); it is part of the message.
    """

    def __init__(self, message: str, where: str = "") -> None:
        self.where = where
        self.detail = message
        super().__init__(f"{where}: {message}" if where else message)


class WrongLength(ProtocolError):
    """A frame or payload is not the length the ICD gives (bytes)."""

    def __init__(self, expected: int, got: int, where: str = "") -> None:
        self.expected = expected
        self.got = got
        super().__init__(f"wrong length: expected {expected} bytes, got {got}", where)


class CrcMismatch(ProtocolError):
    """The crc carried by a frame differs from the crc computed over its bytes."""

    def __init__(self, expected: int, got: int, width: int, where: str = "") -> None:
        self.expected = expected
        self.got = got
        digits = width // 4
        super().__init__(
            f"crc mismatch: computed 0x{expected:0{digits}X}, frame carries 0x{got:0{digits}X}",
            where,
        )


class UnknownType(ProtocolError):
    """A serial payload's type byte is none of 0x01..0x04."""

    def __init__(self, type_byte: int, where: str = "") -> None:
        self.type_byte = type_byte
        super().__init__(f"unknown message type 0x{type_byte:02X} (expected 0x01..0x04)", where)


class UnknownId(ProtocolError):
    """A CAN identifier that is not base + node (node 1..127) of any ICD message."""

    def __init__(self, arbitration_id: int, where: str = "") -> None:
        self.arbitration_id = arbitration_id
        super().__init__(
            f"unknown CAN identifier 0x{arbitration_id:X} (expected 0x180/0x200/0x280/0x700 "
            "+ node 1..127)",
            where,
        )


class FieldOutOfRange(ProtocolError):
    """A field holds a value outside what the ICD allows."""

    def __init__(self, field: str, value: object, allowed: str, where: str = "") -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"field {field!r} = {value!r} out of range (allowed: {allowed})", where)


class FramingError(ProtocolError):
    """A serial frame that is not valid COBS, or longer than any ICD frame."""
