"""Fitting a correction table: the template every method shares.

:meth:`Method.fit` holds everything but the estimate itself: checking the
scans, holding data out, zero-meaning and validating the table (a table that
would make r -> e non-monotonic is refused), the evaluation on held-out data,
the warnings, the Heydemann fit, the metadata. Methods implement one hook,
:meth:`Method._estimate` (the shape python-can gives ``BusABC.recv`` and
``_recv_internal``).
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from ..errors import CalibrationError
from ..reading import ReadingConfig
from ..recording import read_samples
from ..table import Table, TableMeta, now_iso
from .classic import fit_classic
from .ellipse import EllipseFit, fit_ellipse
from .evaluate import Evaluation, evaluate, held_out
from .full import fit_full
from .harmonics import amplitudes
from .scans import ScanData, scan_from_log
from .visibility import suggest_rate

FloatArray = npt.NDArray[np.float64]

MIN_RATE_DEG_S = 0.01
"""Slower than this is not a scan (deg/s)."""


@dataclass(frozen=True)
class Estimate:
    """What a method's hook returns: table values (counts), the harmonics it
    could not see, and notes for the report."""

    values: FloatArray
    unseen: tuple[int, ...]
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class ScanSummary:
    name: str
    samples: int
    invalid: int
    lost: int
    rate_deg_s: float
    duration_s: float


@dataclass(frozen=True)
class CalibrationResult:
    """A fitted table and everything the report says about it."""

    table: Table
    method: str
    evaluation: Evaluation
    uncorrected: Evaluation
    unseen: tuple[int, ...]
    warnings: tuple[str, ...]
    notes: tuple[str, ...]
    scans: tuple[ScanSummary, ...]
    ellipse: EllipseFit
    fit_seconds: float
    harmonics: FloatArray = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        ev = self.evaluation
        return {
            "method": self.method,
            "axis": self.table.meta.axis,
            "node": self.table.meta.node,
            "residual_counts_rms": ev.periodic_rms,
            "heldout_residual_counts_rms": ev.heldout_rms,
            "noise_floor_counts": ev.noise_floor,
            "uncorrected_periodic_counts_rms": ev.periodic_rms_uncorrected,
            "velocity_ripple_before": ev.velocity_ripple_before,
            "velocity_ripple_after": ev.velocity_ripple_after,
            "heldout_samples": ev.heldout_samples,
            "unseen_harmonics": list(self.unseen),
            "warnings": list(self.warnings),
            "notes": list(self.notes),
            "scans": [s.__dict__ for s in self.scans],
            "ellipse": self.ellipse.to_dict(),
            "fit_seconds": self.fit_seconds,
            "max_slope": self.table.max_slope,
        }

    def report(self) -> str:
        ev = self.evaluation
        lines = [
            f"method {self.method}, axis {self.table.meta.axis}, node "
            f"0x{self.table.meta.node:02X}, fitted in {self.fit_seconds:.2f} s"
        ]
        for s in self.scans:
            lines.append(
                f"  scan {s.name}: {s.samples} valid samples over {s.duration_s:.1f} s "
                f"at {s.rate_deg_s:+.4f} deg/s ({s.invalid} invalid, {s.lost} lost)"
            )
        lines += [
            f"  periodic residual (held-out, {ev.heldout_samples} samples): "
            f"{ev.periodic_rms:.4f} counts RMS (uncorrected {ev.periodic_rms_uncorrected:.4f}; "
            f"noise floor {ev.noise_floor:.4f})",
            f"  held-out residual incl. noise: {ev.heldout_rms:.4f} counts RMS",
            f"  apparent-velocity ripple over a ~37-count lag: {ev.velocity_ripple_before:.4f} "
            f"-> {ev.velocity_ripple_after:.4f} counts RMS",
            f"  table: peak {np.max(np.abs(self.table.values)):.4f} counts, "
            f"max dT/dr {self.table.max_slope:.4f}",
        ]
        strongest = sorted(range(1, 64), key=lambda k: -self.harmonics[k])[:6]
        lines.append(
            "  strongest harmonics (k: counts): "
            + ", ".join(f"{k}: {self.harmonics[k]:.3f}" for k in sorted(strongest))
        )
        e = self.ellipse
        lines += [
            f"  ellipse: offsets sin {e.sin_offset:+.1f} cos {e.cos_offset:+.1f} ADC counts, "
            f"amplitudes sin {e.sin_amplitude:.0f} cos {e.cos_amplitude:.0f} (ratio "
            f"{e.ratio:.4f}), phase {e.phase_deg:+.3f} deg",
            f"  ellipse predicts harmonic 1: {e.harmonic1[0]:.3f} counts at {e.harmonic1[1]:+.1f} "
            f"deg, harmonic 2: {e.harmonic2[0]:.3f} counts at {e.harmonic2[1]:+.1f} deg",
            f"  verdict: {e.verdict}",
        ]
        lines += [f"  note: {n}" for n in self.notes]
        lines += [f"WARNING: {w}" for w in self.warnings]
        return "\n".join(lines)


class Method(ABC):
    """A calibration method: ``fit`` is shared, ``_estimate`` is each method's own."""

    name: ClassVar[str]

    def fit(
        self,
        scans: list[ScanData],
        axis: str,
        node: int,
        encoder_serial: str = "",
    ) -> CalibrationResult:
        start = time.perf_counter()
        if not scans:
            raise CalibrationError("no scans given")
        warnings: list[str] = []
        for scan in scans:
            if abs(scan.rate_deg_s) < MIN_RATE_DEG_S:
                raise CalibrationError(
                    f"{scan.name}: the axis moved {scan.rate_deg_s:+.4f} deg/s on average; a "
                    f"constant-velocity scan needs at least {MIN_RATE_DEG_S} deg/s"
                )
            periods = abs(scan.r[-1] - scan.r[0]) / 128.0
            if periods < 20:
                raise CalibrationError(
                    f"{scan.name}: the scan covers {periods:.1f} periods of 128 counts; "
                    "at least 20 are needed"
                )
        train = [s.subset(~held_out(s.n)) for s in scans]
        estimate = self._estimate(train)
        values = estimate.values - float(np.mean(estimate.values))
        meta = TableMeta(
            axis=axis,
            encoder_serial=encoder_serial,
            node=node,
            created=now_iso(),
            method=self.name,
            scans=tuple(s.name for s in scans),
            residual_counts_rms=0.0,
        )
        table = Table(values, meta, f"{self.name} fit of {', '.join(meta.scans)}")
        evaluation = evaluate(table, scans)
        uncorrected = evaluate(None, scans)
        meta = TableMeta(
            **{**meta.__dict__, "residual_counts_rms": round(evaluation.periodic_rms, 6)}
        )
        table = Table(values, meta)
        if estimate.unseen:
            where = ", ".join(f"{s.rate_deg_s:+.3f}" for s in scans)
            warnings.append(
                f"the scans (at {where} deg/s, {scans[0].sample_rate_hz:.0f} Hz sampling) cannot "
                f"see harmonics {', '.join(map(str, estimate.unseen))}: they are left out of the "
                f"table; {self._unseen_hint(scans)}"
            )
        if evaluation.periodic_rms > 3 * evaluation.noise_floor + 0.05:
            warnings.append(
                f"the periodic residual {evaluation.periodic_rms:.3f} counts is well above the "
                f"noise floor {evaluation.noise_floor:.3f}: the table is not complete"
            )
        ellipse = fit_ellipse(
            np.concatenate([s.sin for s in scans]), np.concatenate([s.cos for s in scans])
        )
        summaries = tuple(
            ScanSummary(
                s.name,
                int(s.n.size),
                s.invalid,
                s.lost,
                s.rate_deg_s,
                float(s.n[-1]) / s.sample_rate_hz,
            )
            for s in scans
        )
        return CalibrationResult(
            table=table,
            method=self.name,
            evaluation=evaluation,
            uncorrected=uncorrected,
            unseen=estimate.unseen,
            warnings=tuple(warnings),
            notes=estimate.notes,
            scans=summaries,
            ellipse=ellipse,
            fit_seconds=time.perf_counter() - start,
            harmonics=amplitudes(values),
        )

    @abstractmethod
    def _estimate(self, scans: list[ScanData]) -> Estimate:
        """Table values from the training samples of ``scans``."""

    def _unseen_hint(self, scans: list[ScanData]) -> str:
        """What would see the harmonics this method could not (default: a scan rate)."""
        rate = suggest_rate(scans[0])
        if rate is None:
            return "add scans at other rates"
        return f"a scan at {rate:.3f} deg/s would see every harmonic"


class FullMethod(Method):
    name = "full"

    def _estimate(self, scans: list[ScanData]) -> Estimate:
        fit = fit_full(scans)
        return Estimate(fit.values, fit.unseen)


class ClassicMethod(Method):
    name = "classic"

    def _estimate(self, scans: list[ScanData]) -> Estimate:
        fit = fit_classic(scans)
        lags = "; ".join(f"{odd} and {even} samples" for odd, even in fit.lags)
        notes = (f"lags {lags}; {fit.passes[0]} passes near pi, {fit.passes[1]} near 3 pi/2",)
        return Estimate(fit.values, fit.blind, notes)

    def _unseen_hint(self, scans: list[ScanData]) -> str:
        return (
            "the lag near 3 pi/2 has a zero gain for every multiple of 4 whatever the rate: "
            "use method full"
        )


METHODS: dict[str, type[Method]] = {"full": FullMethod, "classic": ClassicMethod}


def fit_table(
    paths: list[str | Path],
    node: int,
    method: str = "full",
    axis: str | None = None,
    fmt: str = "auto",
    sample_rate_hz: float = 1000.0,
    encoder_serial: str = "",
    config: ReadingConfig | None = None,
) -> CalibrationResult:
    """Read scan recordings and fit a table for EIU ``node``."""
    if method not in METHODS:
        raise CalibrationError(f"unknown method {method!r}; expected one of {sorted(METHODS)}")
    scans = [
        scan_from_log(read_samples(p, fmt), node, str(p), sample_rate_hz, config) for p in paths
    ]
    return METHODS[method]().fit(scans, axis or ("az" if node % 2 else "el"), node, encoder_serial)
