"""Method ``classic``: the 1981 NRAO procedure (SPEC section 2), as a baseline.

Apparent advance over a lag of L samples, v = e(n+L) - e(n), binned by the
phase of the later reading (128 one-count bins):

1. L with an advance of about 64 counts (phi near pi): even harmonics cancel,
   odd ones double, so T += (v_bin - <v>)/2 removes the odd harmonics;
   re-measure with T applied and repeat until v is flat.
2. L with an advance of about 96 counts (phi near 3 pi/2) for the even
   harmonics, added to T and iterated likewise.

Faithful to the memo, including its blind spot: at phi = 3 pi/2 the gain
2|sin(3 k pi/4)| is zero for k = 4, 8, 12, ..., which neither stage sees.
During the iterations T is applied by periodic linear interpolation of its
128 values (the memo's tables were bin look-ups); the resulting table is
then evaluated continuously like any other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import CalibrationError
from .harmonics import HARMONICS, PERIOD
from .scans import ScanData

FloatArray = npt.NDArray[np.float64]

STAGES = (("odd", 64.0), ("even", 96.0))
"""(name, target advance per lag in counts) of the two stages."""
MAX_ITERATIONS = 12
FLAT = 0.002
"""Stop a stage when a pass changes T by less than this RMS (counts), or by
less than twice what the noise of the bin means alone would change it."""


@dataclass(frozen=True)
class ClassicFit:
    """Table values (counts), the lags used per scan and stage, the passes each
    stage took, and the harmonics the lags cannot see."""

    values: FloatArray
    lags: tuple[tuple[int, int], ...]
    passes: tuple[int, int]
    blind: tuple[int, ...]


def apply(values: FloatArray, r: FloatArray) -> FloatArray:
    """r - T(r mod 128) with T linearly interpolated between its 128 values."""
    x = np.mod(r, PERIOD)
    grid = np.arange(PERIOD + 1, dtype=np.float64)
    out: FloatArray = r - np.interp(x, grid, np.append(values, values[0]))
    return out


def lag_for(scan: ScanData, advance: float) -> int:
    """Samples per lag for an advance of about ``advance`` counts."""
    speed = abs(scan.rate_counts_per_sample)
    if speed * 1.0 > advance:
        raise CalibrationError(
            f"{scan.name}: the scan advances {speed:.1f} counts a sample, more than the "
            f"{advance:.0f} counts the classic lag needs; scan slower"
        )
    return max(1, round(advance / speed))


def _dense(scan: ScanData) -> FloatArray:
    grid = np.full(int(scan.n[-1]) + 1, np.nan)
    grid[scan.n] = scan.r
    return grid


def _pass(values: FloatArray, dense: list[FloatArray], lags: list[int]) -> tuple[FloatArray, float]:
    """One re-measurement: (the change to T, counts; the RMS noise of that change)."""
    sums = np.zeros(PERIOD)
    squares = np.zeros(PERIOD)
    counts = np.zeros(PERIOD)
    for grid, lag in zip(dense, lags, strict=True):
        e = apply(values, grid)
        v = e[lag:] - e[:-lag]
        later = grid[lag:]
        ok = np.isfinite(v)
        bins = np.mod(np.rint(later[ok]), PERIOD).astype(np.int64)
        v_ok = v[ok]
        # each scan's own mean advance, so scans of different rates can be pooled
        v_ok = v_ok - v_ok.mean()
        sums += np.bincount(bins, v_ok, PERIOD)
        squares += np.bincount(bins, v_ok * v_ok, PERIOD)
        counts += np.bincount(bins, None, PERIOD)
    if np.any(counts == 0):
        empty = np.flatnonzero(counts == 0)
        raise CalibrationError(
            f"classic: phase bins {empty[:8].tolist()} got no samples; scan longer or faster"
        )
    means = sums / counts
    variance = np.maximum(squares / counts - means**2, 0.0)
    noise = float(np.sqrt(np.mean(variance / counts))) / 2.0
    delta: FloatArray = (means - means.mean()) / 2.0
    return delta, noise


def fit_classic(scans: list[ScanData]) -> ClassicFit:
    dense = [_dense(s) for s in scans]
    values = np.zeros(PERIOD)
    passes = []
    all_lags = []
    phis = []
    for _, advance in STAGES:
        lags = [lag_for(s, advance) for s in scans]
        all_lags.append(lags)
        phis += [
            2 * np.pi * s.rate_counts_per_sample * lag / PERIOD
            for s, lag in zip(scans, lags, strict=True)
        ]
        done = MAX_ITERATIONS
        for i in range(MAX_ITERATIONS):
            delta, noise = _pass(values, dense, lags)
            values = values + delta
            if float(np.sqrt(np.mean(delta**2))) < max(FLAT, 2.0 * noise):
                done = i + 1
                break
        passes.append(done)
    gains = np.array([[abs(1 - np.exp(-1j * k * phi)) for phi in phis] for k in HARMONICS])
    blind = tuple(int(k) for k, g in zip(HARMONICS, gains, strict=True) if g.max() < 0.2)
    lag_pairs = tuple(zip(all_lags[0], all_lags[1], strict=True))
    return ClassicFit(values - values.mean(), lag_pairs, (passes[0], passes[1]), blind)
