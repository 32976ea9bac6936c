"""The two checksums of the ICD, table driven.

* CRC-8/SAE-J1850: width 8, poly 0x1D, init 0xFF, not reflected, xorout 0xFF
  (check value of ``b"123456789"`` is 0x4B). CAN frames, ICD section 3.
* CRC-16/CCITT-FALSE: width 16, poly 0x1021, init 0xFFFF, not reflected,
  xorout 0 (check value 0x29B1). Serial frames, ICD section 4.
"""

from __future__ import annotations

from collections.abc import Iterable


def _table8(poly: int) -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ poly) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


def _table16(poly: int) -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ poly) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
        table.append(crc)
    return tuple(table)


CRC8_TABLE: tuple[int, ...] = _table8(0x1D)
CRC16_TABLE: tuple[int, ...] = _table16(0x1021)


def crc8_sae_j1850(data: Iterable[int]) -> int:
    """CRC-8/SAE-J1850 of ``data`` (0..255)."""
    crc = 0xFF
    table = CRC8_TABLE
    for byte in data:
        crc = table[crc ^ byte]
    return crc ^ 0xFF


def crc16_ccitt_false(data: Iterable[int]) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (0..65535)."""
    crc = 0xFFFF
    table = CRC16_TABLE
    for byte in data:
        crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ byte]
    return crc


def can_crc(arbitration_id: int, data7: bytes) -> int:
    """The CAN frame crc of ICD section 3: over the 11-bit id as a little-endian
    u16, then data bytes 0..6."""
    crc = 0xFF
    table = CRC8_TABLE
    crc = table[crc ^ (arbitration_id & 0xFF)]
    crc = table[crc ^ (arbitration_id >> 8)]
    for byte in data7:
        crc = table[crc ^ byte]
    return crc ^ 0xFF
