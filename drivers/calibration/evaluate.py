"""How good a table is, measured the same way for every method.

On held-out samples (blocks of 16 samples, one block in five, never used by
a fit): the corrected readings e = r - T(r mod 128) minus a smooth trajectory
(a spline fitted to the training samples' corrected readings). Its RMS is
the held-out residual (noise included); its mean in each of 128 phase bins
is the periodic residual the table left, next to the floor that noise alone
would give. The apparent velocity over a lag of about 37 counts (a phase at
which no harmonic 1..63 has a zero gain) binned by phase shows how flat the
re-measured velocity is, before and after the table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..table import Table
from .harmonics import PERIOD
from .scans import ScanData
from .spline import cubic_basis, fit_spline, knot_spacing

FloatArray = npt.NDArray[np.float64]
BLOCK = 16
HELD_OUT_EVERY = 5
FLATNESS_ADVANCE = 37.0
"""Counts per lag for the velocity flatness: 37/128 of a period, no k <= 63 blind."""


def held_out(n: npt.NDArray[np.int64]) -> npt.NDArray[np.bool_]:
    """True for the held-out samples: one block of 16 in every 5."""
    out: npt.NDArray[np.bool_] = (n // BLOCK) % HELD_OUT_EVERY == 2
    return out


@dataclass(frozen=True)
class Evaluation:
    """Figures of one table on held-out data, counts (velocity: counts per lag)."""

    heldout_rms: float
    periodic_rms: float
    periodic_rms_uncorrected: float
    noise_floor: float
    velocity_ripple_before: float
    velocity_ripple_after: float
    heldout_samples: int


def residuals(scan: ScanData, corrected: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(residual of every sample against the training trajectory, trajectory)."""
    train = ~held_out(scan.n)
    line = corrected[0] + scan.rate_counts_per_sample * scan.n
    y = corrected - line
    span = int(scan.n[-1])
    spacing = knot_spacing(scan.rate_counts_per_sample, span)
    coef = fit_spline(cubic_basis(scan.n[train], spacing, span), y[train])
    trajectory = cubic_basis(scan.n, spacing, span).evaluate(coef)
    return y - trajectory, trajectory + line


def _bin_rms(r: FloatArray, resid: FloatArray) -> tuple[float, float]:
    bins = np.mod(np.rint(r), PERIOD).astype(np.int64)
    counts = np.bincount(bins, None, PERIOD)
    sums = np.bincount(bins, resid, PERIOD)
    filled = counts > 0
    means = sums[filled] / counts[filled]
    means -= means.mean()
    sigma = float(np.std(resid))
    floor = sigma / np.sqrt(max(float(np.mean(counts[filled])), 1.0))
    return float(np.sqrt(np.mean(means**2))), float(floor)


def _ripple(scan: ScanData, e: FloatArray, trajectory: FloatArray) -> float:
    """RMS over phase bins of the apparent advance over a lag of ~37 counts
    minus the trajectory's advance (counts per lag)."""
    speed = abs(scan.rate_counts_per_sample)
    lag = max(1, round(FLATNESS_ADVANCE / max(speed, 1e-9)))
    size = int(scan.n[-1]) + 1
    grid_e = np.full(size, np.nan)
    grid_t = np.full(size, np.nan)
    grid_r = np.full(size, np.nan)
    grid_e[scan.n] = e
    grid_t[scan.n] = trajectory
    grid_r[scan.n] = scan.r
    v = (grid_e[lag:] - grid_e[:-lag]) - (grid_t[lag:] - grid_t[:-lag])
    ok = np.isfinite(v)
    rms, _ = _bin_rms(grid_r[lag:][ok], v[ok])
    return rms


def evaluate(table: Table | None, scans: list[ScanData]) -> Evaluation:
    """The figures of ``table`` (None: no correction) on ``scans``."""
    heldout: list[FloatArray] = []
    heldout_r: list[FloatArray] = []
    raw_resid: list[FloatArray] = []
    ripple_before: list[float] = []
    ripple_after: list[float] = []
    for scan in scans:
        e = scan.r if table is None else table.correct_array(scan.r)
        resid, traj = residuals(scan, e)
        raw, raw_traj = residuals(scan, scan.r)
        mask = held_out(scan.n)
        heldout.append(resid[mask])
        heldout_r.append(scan.r[mask])
        raw_resid.append(raw[mask])
        ripple_after.append(_ripple(scan, e, traj))
        ripple_before.append(_ripple(scan, scan.r, raw_traj))
    resid_all = np.concatenate(heldout)
    r_all = np.concatenate(heldout_r)
    periodic, floor = _bin_rms(r_all, resid_all)
    periodic_raw, _ = _bin_rms(r_all, np.concatenate(raw_resid))
    return Evaluation(
        heldout_rms=float(np.sqrt(np.mean(resid_all**2))),
        periodic_rms=periodic,
        periodic_rms_uncorrected=periodic_raw,
        noise_floor=floor,
        velocity_ripple_before=float(np.mean(ripple_before)),
        velocity_ripple_after=float(np.mean(ripple_after)),
        heldout_samples=int(resid_all.size),
    )
