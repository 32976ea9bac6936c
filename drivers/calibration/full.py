"""Method ``full``: every harmonic 1..63 by joint least squares.

For every valid sample j of scan s:

    r_j = P_s(n_j) + sum_k a_k cos(k theta_j) + b_k sin(k theta_j),
    theta_j = 2 pi (r_j mod 128)/128

with P_s a cubic spline in sample number per scan (the drive's true motion,
wander and all) and the harmonics shared by all scans: that is the table,
indexed by the reading as the table is. Unlike the lag procedure, no
harmonic has a zero gain; one is unseen only where its aliased frequency at
the scan's rate falls into the band the trajectory occupies. The spline is
eliminated with its Schur complement; each harmonic's *visibility* is the
fraction of its regressor the trajectory cannot explain, and a harmonic with
a visibility under 10 % in all scans together is left out and reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .harmonics import HARMONICS, regressors, table_values
from .scans import ScanData
from .spline import cubic_basis, knot_spacing
from .visibility import predicted_unseen

FloatArray = npt.NDArray[np.float64]
MIN_VISIBILITY = 0.1


@dataclass(frozen=True)
class FullFit:
    """Table values (counts), visibility per harmonic 1..63 (0..1) and the
    harmonics that were left out."""

    values: FloatArray
    visibility: FloatArray
    unseen: tuple[int, ...]


def fit_full(scans: list[ScanData]) -> FullFit:
    """Fit the table to ``scans`` (training samples only)."""
    k2 = 2 * HARMONICS.size
    hth = np.zeros((k2, k2))
    hty = np.zeros(k2)
    schur = np.zeros((k2, k2))
    rhs = np.zeros(k2)
    for scan in scans:
        # remove the straight line first: the spline represents it exactly, and
        # small numbers keep the normal equations well conditioned
        y = scan.r - scan.r[0] - scan.rate_counts_per_sample * scan.n
        h = regressors(scan.r)
        basis = cubic_basis(scan.n, knot_spacing(scan.rate_counts_per_sample, int(scan.n[-1])))
        btb = basis.gram()
        btb[np.diag_indices_from(btb)] += 1e-9 * float(np.mean(np.diag(btb)))
        bth = basis.project(h)
        bty = basis.project(y)
        solved = np.linalg.solve(btb, np.concatenate([bth, bty[:, None]], axis=1))
        hth_s = h.T @ h
        hty_s = h.T @ y
        hth += hth_s
        hty += hty_s
        schur += hth_s - bth.T @ solved[:, :k2]
        rhs += hty_s - bth.T @ solved[:, k2]
    diag = np.maximum(np.diag(hth), 1e-300)
    vis_each = np.diag(schur) / diag
    k = HARMONICS.size
    visibility = np.minimum(vis_each[:k], vis_each[k:])
    # cosine and sine of one harmonic that the data cannot tell apart (aliased
    # onto 0.5 cycles/sample by a rate that holds still there)
    cs = schur[np.arange(k), np.arange(k) + k]
    merged = np.abs(cs) > 0.98 * np.sqrt(
        np.maximum(np.diag(schur)[:k] * np.diag(schur)[k:], 1e-300)
    )
    visibility = np.where(merged, 0.0, visibility)
    predicted: set[int] = set()
    for scan in scans:
        predicted.update(predicted_unseen(scan))
    # a harmonic is seen if the trajectory cannot explain it, and if no scan's
    # rates alias it onto the trajectory (the diagonal measure misses that when
    # the periodic error itself phase-modulates the regressor)
    seen = (visibility >= MIN_VISIBILITY) & ~np.isin(HARMONICS, sorted(predicted))
    if len(scans) > 1:
        # several scans: a harmonic one scan aliases may be seen by the others
        seen = visibility >= MIN_VISIBILITY
        for k in predicted:
            if all(k in predicted_unseen(s) for s in scans):
                seen[k - 1] = False
    keep = np.concatenate([seen, seen])
    coef = np.zeros(k2)
    if np.any(keep):
        s = schur[np.ix_(keep, keep)]
        coef[keep] = np.linalg.solve(s, rhs[keep])
    unseen = tuple(int(x) for x in HARMONICS[~seen])
    return FullFit(table_values(coef), np.clip(visibility, 0.0, 1.0), unseen)
