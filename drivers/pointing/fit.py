"""Fitting a pointing model to a session (SPEC section 5).

Linear least squares over any subset of P1..P9 (P6 never), on top of the
model that was loaded during the session: the offsets are the corrections
that were missing, so the new model is the old one plus the fit. Residuals
are weighed on the sky: the azimuth residual times cos El. Outliers are
rejected by an iterated 3-sigma clip on the sky distance. The report has
1-sigma uncertainties (scaled by the reduced chi-square), the correlation
matrix, the RMS before and after, the rejected points, and warnings for
pairs the sky coverage cannot separate (|correlation| > 0.95) or an
ill-conditioned fit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..errors import PointingError
from .model import NAMES, PointingModel
from .session import Session

FloatArray = npt.NDArray[np.float64]
DEFAULT_TERMS = tuple(n for n in NAMES if n != "P6")
CLIP_SIGMA = 3.0
CORRELATION_LIMIT = 0.95
CONDITION_LIMIT = 1e6


def design(az: FloatArray, el: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(A_az, A_el): arcsec of dAz and dEl per arcsec of each of P1..P9 (N x 9)."""
    a = np.radians(az)
    e = np.radians(el)
    sa, ca, se, ce = np.sin(a), np.cos(a), np.sin(e), np.cos(e)
    z = np.zeros_like(a)
    sec = 1.0 / np.maximum(ce, 1e-12)
    tan = se * sec
    a_az = np.column_stack([1 + z, sec, tan, -ca * tan, sa * tan, z, z, z, z])
    a_el = np.column_stack([z, z, z, sa, ca, z, 1 + z, se, ce])
    return a_az, a_el


@dataclass(frozen=True)
class ModelFit:
    """The outcome of a fit; angles in arcsec (sky: azimuth times cos El)."""

    model: PointingModel
    terms: tuple[str, ...]
    values: dict[str, float]
    sigma: dict[str, float]
    correlation: FloatArray
    rms_before: float
    rms_after: float
    chi2: float
    dof: int
    used: int
    outliers: tuple[int, ...]
    """Indices (0-based rows) of the rejected points."""
    outlier_lines: tuple[int, ...]
    residual_az_sky: FloatArray = field(repr=False)
    residual_el: FloatArray = field(repr=False)
    warnings: tuple[str, ...] = ()
    condition: float = 0.0

    def to_dict(self) -> dict[str, object]:
        return {
            "terms": list(self.terms),
            "parameters_arcsec": self.model.as_dict(),
            "fitted_arcsec": self.values,
            "sigma_arcsec": self.sigma,
            "correlation": {
                a: {b: float(self.correlation[i, j]) for j, b in enumerate(self.terms)}
                for i, a in enumerate(self.terms)
            },
            "rms_before_arcsec": self.rms_before,
            "rms_after_arcsec": self.rms_after,
            "chi2": self.chi2,
            "dof": self.dof,
            "points_used": self.used,
            "outliers": [int(i) for i in self.outliers],
            "outlier_lines": list(self.outlier_lines),
            "condition": self.condition,
            "warnings": list(self.warnings),
        }

    def table(self) -> str:
        lines = ["term      value (arcsec)   1-sigma"]
        for t in self.terms:
            lines.append(f"{t:<6} {self.values[t]:>14.3f} {self.sigma[t]:>9.3f}")
        lines.append(
            f"points used {self.used}, rejected {len(self.outliers)}"
            + (f" (lines {', '.join(map(str, self.outlier_lines))})" if self.outliers else "")
        )
        lines.append(
            f"sky RMS before {self.rms_before:.2f} arcsec, after {self.rms_after:.2f} "
            f"arcsec; chi2 {self.chi2:.1f} for {self.dof} degrees of freedom"
        )
        lines.append("correlations:")
        lines.append("        " + " ".join(f"{t:>6}" for t in self.terms))
        for i, t in enumerate(self.terms):
            lines.append(
                f"{t:<6}  "
                + " ".join(f"{self.correlation[i, j]:>6.2f}" for j in range(len(self.terms)))
            )
        lines += [f"WARNING: {w}" for w in self.warnings]
        return "\n".join(lines)


def _sky_rms(raz: FloatArray, rel: FloatArray) -> float:
    return float(np.sqrt(np.mean(np.concatenate([raz, rel]) ** 2)))


def fit_model(
    session: Session,
    terms: tuple[str, ...] = DEFAULT_TERMS,
    base: PointingModel | None = None,
    clip: float = CLIP_SIGMA,
) -> ModelFit:
    """Fit ``terms`` to ``session``; the result's model is ``base`` plus the fit."""
    base = base or PointingModel()
    bad = [t for t in terms if t not in NAMES or t == "P6"]
    if bad or not terms:
        raise PointingError(
            f"terms {bad or '(none)'} cannot be fitted; choose from {', '.join(DEFAULT_TERMS)}"
        )
    if len(set(terms)) != len(terms):
        raise PointingError(f"terms given twice: {terms}")
    idx = [NAMES.index(t) for t in terms]
    n = len(session)
    if 2 * n <= len(terms):
        raise PointingError(
            f"{session.source}: {n} points give {2 * n} equations, not enough for "
            f"{len(terms)} terms"
        )
    a_az, a_el = design(session.az, session.el)
    cos_el = np.cos(np.radians(session.el))
    w = np.sqrt(session.weight)
    # rows on the sky: azimuth rows times cos El
    rows = np.vstack([a_az[:, idx] * (cos_el * w)[:, None], a_el[:, idx] * w[:, None]])
    obs = np.concatenate([session.offset_az * cos_el * w, session.offset_el * w])
    keep = np.ones(n, dtype=bool)
    rms_before = _sky_rms(session.offset_az * cos_el, session.offset_el)
    for _ in range(20):
        mask = np.concatenate([keep, keep])
        coef, *_ = np.linalg.lstsq(rows[mask], obs[mask], rcond=None)
        raz = (session.offset_az - a_az[:, idx] @ coef) * cos_el
        rel = session.offset_el - a_el[:, idx] @ coef
        dist = np.hypot(raz, rel)
        sigma = float(np.sqrt(np.mean(np.concatenate([raz[keep], rel[keep]]) ** 2)))
        new_keep = dist <= clip * sigma * np.sqrt(2.0) if sigma > 0 else keep
        if np.array_equal(new_keep, keep) or new_keep.sum() * 2 <= len(terms):
            break
        keep = new_keep
    mask = np.concatenate([keep, keep])
    a_used = rows[mask]
    resid = obs[mask] - a_used @ coef
    dof = int(a_used.shape[0] - len(terms))
    chi2_scale = float(resid @ resid) / max(dof, 1)
    normal = a_used.T @ a_used
    cond = float(np.linalg.cond(normal))
    cov = np.linalg.pinv(normal) * chi2_scale
    sig = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sig, sig)
    corr = np.nan_to_num(corr)
    warnings = []
    for i in range(len(terms)):
        for j in range(i + 1, len(terms)):
            if abs(corr[i, j]) > CORRELATION_LIMIT:
                warnings.append(
                    f"{terms[i]} and {terms[j]} cannot be separated by this sky coverage "
                    f"(correlation {corr[i, j]:+.3f}): observe sources over a wider range of "
                    "azimuth and elevation, or fit fewer terms"
                )
    if cond > CONDITION_LIMIT:
        warnings.append(f"the fit is ill-conditioned (condition number {cond:.2g})")
    fitted = dict(base.as_dict())
    for t, c in zip(terms, coef, strict=True):
        fitted[t] += float(c)
    model = PointingModel.from_mapping(fitted)
    outliers = tuple(int(i) for i in np.flatnonzero(~keep))
    lines = tuple(session.lines[i] for i in outliers) if session.lines else ()
    raz_all = (session.offset_az - a_az[:, idx] @ coef) * cos_el
    rel_all = session.offset_el - a_el[:, idx] @ coef
    return ModelFit(
        model=model,
        terms=tuple(terms),
        values={t: float(c) for t, c in zip(terms, coef, strict=True)},
        sigma={t: float(s) for t, s in zip(terms, sig, strict=True)},
        correlation=corr,
        rms_before=rms_before,
        rms_after=_sky_rms(raz_all[keep], rel_all[keep]),
        chi2=float(resid @ resid),
        dof=dof,
        used=int(keep.sum()),
        outliers=outliers,
        outlier_lines=lines,
        residual_az_sky=raz_all,
        residual_el=rel_all,
        warnings=tuple(warnings),
        condition=cond,
    )


@dataclass(frozen=True)
class FirstLight:
    """P1, P2, P7 (arcsec) from two or three sources."""

    p1: float
    p2: float
    p7: float
    points: int

    def model(self, base: PointingModel | None = None) -> PointingModel:
        values = (base or PointingModel()).as_dict()
        values["P1"] += self.p1
        values["P2"] += self.p2
        values["P7"] += self.p7
        return PointingModel.from_mapping(values)


def first_light(session: Session) -> FirstLight:
    """The first model of SPEC section 5: P2 from the azimuth offsets of sources
    at different elevations, P2 = (dAz1 - dAz0)/(sec El1 - sec El0), P1 the
    rest, P7 the mean elevation offset. Three sources: least squares."""
    n = len(session)
    if n not in (2, 3):
        raise PointingError(f"{session.source}: first light takes 2 or 3 sources, got {n}")
    sec = 1.0 / np.cos(np.radians(session.el))
    if np.ptp(sec) < 0.05:
        raise PointingError(
            f"{session.source}: the sources' elevations {session.el.tolist()} deg are too close "
            "to tell P1 from P2: sec El must differ by at least 0.05 (e.g. 30 and 60 deg)"
        )
    if n == 2:
        p2 = float((session.offset_az[1] - session.offset_az[0]) / (sec[1] - sec[0]))
        p1 = float(session.offset_az[0] - p2 * sec[0])
    else:
        a = np.column_stack([np.ones(n), sec])
        (p1, p2), *_ = np.linalg.lstsq(a, session.offset_az, rcond=None)
    return FirstLight(float(p1), float(p2), float(np.mean(session.offset_el)), n)
