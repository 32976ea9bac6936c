"""Smooth saturation of a correction at its limit.

Identity up to a knee at 80 % of the limit; above it
``knee + (limit - knee) * tanh((|x| - knee)/(limit - knee))`` with the sign of
x: continuous with its first two derivatives, never above the limit, so a
correction that grows without bound near the zenith (tan El, sec El) flattens
out instead of jumping or raising.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

KNEE = 0.8


def saturate(x: float, limit: float) -> tuple[float, bool]:
    """(saturated value, whether it was beyond the knee) for a scalar."""
    knee = KNEE * limit
    a = abs(x)
    if a <= knee:
        return x, False
    span = limit - knee
    y = knee + span * math.tanh((a - knee) / span)
    return (y if x > 0 else -y), True


def saturate_array(
    x: npt.NDArray[np.float64], limit: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """Vectorised :func:`saturate`."""
    knee = KNEE * limit
    a = np.abs(x)
    over = a > knee
    span = limit - knee
    y = np.where(over, np.sign(x) * (knee + span * np.tanh((a - knee) / span)), x)
    return y, over
