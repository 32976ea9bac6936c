"""Uniform cubic B-splines in sample number: the smooth trajectory of a scan.

A drive that wanders by 0.5 % over seconds moves its true position smoothly;
a cubic spline with knots every ``spacing`` samples follows it, while the
periodic error (harmonics of the 128-count period, many cycles per knot
interval) is left for the harmonics. Normal equations are accumulated with
``np.add.reduceat`` over the (sorted) knot intervals, so N samples cost O(N).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SplineBasis:
    """Basis of N samples: sample i depends on coefficients idx[i]..idx[i]+3
    with weights w[i, 0..3]; ``size`` coefficients in all."""

    idx: npt.NDArray[np.int64]
    w: FloatArray
    size: int
    spacing: float

    def evaluate(self, coef: FloatArray) -> FloatArray:
        """Spline values at the samples."""
        out: FloatArray = np.zeros(self.idx.shape[0])
        for j in range(4):
            out += self.w[:, j] * coef[self.idx + j]
        return out

    def _groups(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        starts = np.flatnonzero(np.concatenate([[True], np.diff(self.idx) != 0]))
        return starts, self.idx[starts]

    def gram(self) -> FloatArray:
        """B^T B (size x size)."""
        starts, u = self._groups()
        g: FloatArray = np.zeros((self.size, self.size))
        for j in range(4):
            for k in range(j, 4):
                s = np.add.reduceat(self.w[:, j] * self.w[:, k], starts)
                g[u + j, u + k] += s
                if k != j:
                    g[u + k, u + j] += s
        return g

    def project(self, y: FloatArray) -> FloatArray:
        """B^T y for y of shape (N,) or (N, K)."""
        starts, u = self._groups()
        shape = (self.size, *y.shape[1:])
        out: FloatArray = np.zeros(shape)
        for j in range(4):
            wj = self.w[:, j] if y.ndim == 1 else self.w[:, j : j + 1]
            out[u + j] += np.add.reduceat(wj * y, starts, axis=0)
        return out


def cubic_basis(n: npt.NDArray[np.int64], spacing: float, span: int | None = None) -> SplineBasis:
    """The uniform cubic B-spline basis over sample numbers ``n`` (sorted, from
    0), with knots every ``spacing`` samples up to ``span`` (default n[-1]):
    bases over subsets of one scan with the same ``span`` share coefficients."""
    x = n.astype(np.float64) / spacing
    last = int(np.floor((n[-1] if span is None else span) / spacing))
    i = np.minimum(np.floor(x).astype(np.int64), last)
    t = x - i
    t2 = t * t
    t3 = t2 * t
    w = np.empty((n.shape[0], 4))
    w[:, 0] = (1 - t) ** 3 / 6
    w[:, 1] = (3 * t3 - 6 * t2 + 4) / 6
    w[:, 2] = (-3 * t3 + 3 * t2 + 3 * t + 1) / 6
    w[:, 3] = t3 / 6
    return SplineBasis(i, w, last + 4, spacing)


def knot_spacing(rate_counts_per_sample: float, duration_samples: int) -> float:
    """Knot spacing (samples) for a scan: 2.5 fundamental periods of the
    periodic error (so the spline cannot follow harmonic 1), at least 20
    samples, at most a quarter of the scan."""
    speed = max(abs(rate_counts_per_sample), 1e-9)
    spacing = 2.5 * 128.0 / speed
    return float(min(max(spacing, 20.0), max(duration_samples / 4.0, 20.0)))


def fit_spline(basis: SplineBasis, y: FloatArray, ridge: float = 1e-9) -> FloatArray:
    """Least-squares spline coefficients for samples y."""
    g = basis.gram()
    g[np.diag_indices_from(g)] += ridge * max(1.0, float(np.mean(np.diag(g))))
    coef = np.linalg.solve(g, basis.project(y))
    return np.asarray(coef, dtype=np.float64)
