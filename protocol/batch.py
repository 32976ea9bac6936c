"""A numpy batch decoder for EncoderSample CAN frames (a recorded dump).

Many frames at once: crc check, Gray to binary, fields as arrays, and a
validity mask with one reason code per frame. A property test proves it
agrees bit for bit with :func:`protocol.canframe.decode_can_construct`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .canframe import CAN_BASE, CAN_DLC
from .crc import CRC8_TABLE
from .gray import GRAY14_TO_BINARY_NP
from .messages import MessageType

_CRC8 = np.asarray(CRC8_TABLE, dtype=np.uint8)


class Reason(enum.IntEnum):
    """Why a frame of a batch is not a usable sample (0 = it is)."""

    OK = 0
    WRONG_LENGTH = 1
    CRC_MISMATCH = 2
    UNKNOWN_ID = 3
    NOT_ENCODER_SAMPLE = 4
    RESERVED_BIT = 5
    EIU_FAULT = 6


REASON_CODES: dict[int, str] = {r.value: r.name.lower() for r in Reason}
"""Reason code -> the short name used in JSON output."""


@dataclass(frozen=True)
class EncoderBatch:
    """Decoded fields of N frames, one array element per frame.

    Fields of frames whose reason is WRONG_LENGTH, UNKNOWN_ID or
    NOT_ENCODER_SAMPLE are zero; a CRC_MISMATCH frame keeps the fields its
    bytes say (for diagnostics), but is never valid. ``coarse`` is binary (LSB = 64 counts);
    ``sin``/``cos`` are ADC counts.
    """

    node: npt.NDArray[np.uint8]
    counter: npt.NDArray[np.uint8]
    coarse_gray: npt.NDArray[np.uint16]
    coarse: npt.NDArray[np.uint16]
    fault: npt.NDArray[np.bool_]
    sin: npt.NDArray[np.int16]
    cos: npt.NDArray[np.int16]
    reason: npt.NDArray[np.uint8]

    @property
    def valid(self) -> npt.NDArray[np.bool_]:
        """True where the frame is an intact, trustworthy EncoderSample."""
        return self.reason == Reason.OK

    def __len__(self) -> int:
        return int(self.reason.shape[0])


def decode_encoder_batch(
    ids: npt.ArrayLike,
    data: npt.ArrayLike,
    lengths: npt.ArrayLike | None = None,
) -> EncoderBatch:
    """Decode N CAN frames as EncoderSamples.

    ``ids``: (N,) identifiers; ``data``: (N, 8) bytes (shorter frames padded
    with anything); ``lengths``: (N,) data lengths (bytes), default all 8.
    """
    ids_a = np.asarray(ids, dtype=np.int64).reshape(-1)
    raw = np.asarray(data, dtype=np.uint8)
    if raw.ndim != 2 or raw.shape[0] != ids_a.shape[0] or raw.shape[1] < CAN_DLC:
        raise ValueError(
            f"data must be (N, >=8) bytes for N={ids_a.shape[0]} ids, got shape {raw.shape}"
        )
    raw = raw[:, :CAN_DLC]
    n = ids_a.shape[0]
    lens = (
        np.full(n, CAN_DLC, dtype=np.int64)
        if lengths is None
        else np.asarray(lengths, dtype=np.int64).reshape(-1)
    )
    if lens.shape[0] != n:
        raise ValueError(f"lengths must have {n} entries, got {lens.shape[0]}")

    node = (ids_a & 0x7F).astype(np.uint8)
    base = ids_a - (ids_a & 0x7F)
    in_range = (ids_a >= 0) & (ids_a <= 0x7FF) & (node != 0)
    known = np.isin(base, list(CAN_BASE.values())) & in_range
    is_encoder = known & (base == CAN_BASE[MessageType.ENCODER_SAMPLE])

    id8 = (ids_a & 0xFFFF).astype(np.uint16)
    crc = _CRC8[np.uint8(0xFF) ^ (id8 & 0xFF).astype(np.uint8)]
    crc = _CRC8[crc ^ (id8 >> 8).astype(np.uint8)]
    for j in range(7):
        crc = _CRC8[crc ^ raw[:, j]]
    crc = crc ^ np.uint8(0xFF)

    word = raw[:, 0].astype(np.uint16) | (raw[:, 1].astype(np.uint16) << 8)
    reason = np.zeros(n, dtype=np.uint8)
    fault = (word & 0x8000) != 0
    reason[fault] = Reason.EIU_FAULT
    reason[(word & 0x4000) != 0] = Reason.RESERVED_BIT
    reason[crc != raw[:, 7]] = Reason.CRC_MISMATCH
    reason[lens != CAN_DLC] = Reason.WRONG_LENGTH
    reason[known & ~is_encoder] = Reason.NOT_ENCODER_SAMPLE
    reason[~known] = Reason.UNKNOWN_ID

    decoded = is_encoder & (lens == CAN_DLC)  # fields read (even when crc fails)
    keep = decoded.astype(np.uint16)
    coarse_gray = (word & 0x3FFF) * keep
    sin = (raw[:, 2].astype(np.uint16) | (raw[:, 3].astype(np.uint16) << 8)).view(np.int16)
    cos = (raw[:, 4].astype(np.uint16) | (raw[:, 5].astype(np.uint16) << 8)).view(np.int16)
    keep16 = keep.view(np.int16)
    return EncoderBatch(
        node=np.where(known, node, 0).astype(np.uint8),
        counter=(raw[:, 6] * decoded).astype(np.uint8),
        coarse_gray=coarse_gray.astype(np.uint16),
        coarse=GRAY14_TO_BINARY_NP[coarse_gray],
        fault=fault & decoded,
        sin=(sin * keep16).astype(np.int16),
        cos=(cos * keep16).astype(np.int16),
        reason=reason,
    )
