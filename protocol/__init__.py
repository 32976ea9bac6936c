"""Bytes <-> typed messages of the ICD, for CAN and the serial link. No I/O.

This package imports neither ``can`` nor ``serial``: it turns bytes into
frozen message values and back, and nothing else.
"""

from .batch import EncoderBatch, Reason, decode_encoder_batch
from .canframe import can_id, decode_can_construct, encode_can, split_can_id
from .counters import CounterEvent, CounterTracker, CounterVerdict
from .errors import (
    CrcMismatch,
    FieldOutOfRange,
    FramingError,
    ProtocolError,
    UnknownId,
    UnknownType,
    WrongLength,
)
from .fastpath import decode_can, decode_payload, encode_can_fast
from .messages import (
    AxisState,
    AxisStatus,
    DriveMode,
    DriveSetpoint,
    EncoderSample,
    Heartbeat,
    Message,
    MessageType,
    NmtState,
    StatusFlags,
)
from .serialframe import decode_payload_construct, encode_payload, encode_serial
from .stream import StreamDecoder

__all__ = [
    "AxisState",
    "AxisStatus",
    "CounterEvent",
    "CounterTracker",
    "CounterVerdict",
    "CrcMismatch",
    "DriveMode",
    "DriveSetpoint",
    "EncoderBatch",
    "EncoderSample",
    "FieldOutOfRange",
    "FramingError",
    "Heartbeat",
    "Message",
    "MessageType",
    "NmtState",
    "ProtocolError",
    "Reason",
    "StatusFlags",
    "StreamDecoder",
    "UnknownId",
    "UnknownType",
    "WrongLength",
    "can_id",
    "decode_can",
    "decode_can_construct",
    "decode_encoder_batch",
    "decode_payload",
    "decode_payload_construct",
    "encode_can",
    "encode_can_fast",
    "encode_payload",
    "encode_serial",
    "split_can_id",
]
