"""Reflected binary (Gray) code, as the EIU latches the 14 coarse tracks."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

COARSE_BITS = 14
COARSE_MASK = (1 << COARSE_BITS) - 1


def gray_to_binary(gray: int) -> int:
    """Decode a Gray-coded word (any width) to binary."""
    value = gray
    shift = gray >> 1
    while shift:
        value ^= shift
        shift >>= 1
    return value


def binary_to_gray(value: int) -> int:
    """Encode a non-negative binary integer as reflected binary (Gray) code."""
    return value ^ (value >> 1)


def _build_table() -> tuple[int, ...]:
    return tuple(gray_to_binary(g) for g in range(1 << COARSE_BITS))


GRAY14_TO_BINARY: tuple[int, ...] = _build_table()
"""Lookup table: 14-bit Gray word -> binary (16384 entries)."""

GRAY14_TO_BINARY_NP: npt.NDArray[np.uint16] = np.asarray(GRAY14_TO_BINARY, dtype=np.uint16)


def gray_to_binary_array(gray: npt.ArrayLike) -> npt.NDArray[np.uint16]:
    """Vectorised :func:`gray_to_binary` for 14-bit words (higher bits ignored)."""
    g = np.asarray(gray).astype(np.uint16) & COARSE_MASK
    out: npt.NDArray[np.uint16] = GRAY14_TO_BINARY_NP[g]
    return out
