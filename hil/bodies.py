"""The simulator's Sun, Moon and planets: discs where they are, and how much of
the beam each fills.

:func:`load_bodies` reads ``hil/data/bodies.toml`` (each body's radius and
brightness temperature spectrum, with where they come from).
:func:`body_topocentric` puts a body on the sky of the site: its barycentric
position from JPL DE421 (``jplephem`` reading ``de421.bsp`` of the package
``skyfield-data``) at TDB ~ TT (the 1.7 ms difference moves the Moon by
2 mas), less the observer's barycentric position (ERFA's ``apco13``, the site
included: the Moon's diurnal parallax), iterated for light time, then
aberration, light deflection and the Earth's rotation with ERFA's ``atciq`` and
``atioq`` and no refraction, as :mod:`.sky` does for the compact sources
(UT1 = UTC, no polar motion: the simulator's own truth). The distance gives
the apparent radius.

:func:`disc_fraction` is the fraction of a circular Gaussian beam's integral
(normalised: 1 over the whole sky) that lies inside a disc of radius ``R``
whose centre is ``d`` from the beam's axis: with ``s = FWHM / sqrt(8 ln 2)``,

    f(d) = int_0^R (r / s^2) exp(-(r^2 + d^2) / (2 s^2)) I0(r d / s^2) dr

(the beam integrated around each circle of radius ``r`` about the disc's
centre: the Marcum Q function, 1 - Q1(d/s, R/s)), by Gauss-Legendre
quadrature over the part of ``0..R`` within 10 s of ``d``. At ``d = 0`` it is
``1 - exp(-R^2 / (2 s^2))``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any

import erfa
import numpy as np
import numpy.typing as npt

from .sky import UNIX_EPOCH_JD, Site, SkyFileError

FloatArray = npt.NDArray[np.float64]
BODIES_FILE = "bodies.toml"
AU_KM = 149597870.7
LIGHT_AU_PER_DAY = 173.1446326846693
"""The speed of light in au/day (IAU 2012 au)."""
CHAINS: dict[str, tuple[tuple[int, int], ...]] = {
    "sun": ((0, 10),),
    "moon": ((0, 3), (3, 301)),
    "mercury": ((0, 1), (1, 199)),
    "venus": ((0, 2), (2, 299)),
    "mars": ((0, 4), (4, 499)),
    "jupiter": ((0, 5),),
    "saturn": ((0, 6),),
    "uranus": ((0, 7),),
    "neptune": ((0, 8),),
    "earth": ((0, 3), (3, 399)),
}
"""DE421's segments (center, target) summed to each body's barycentric position."""
NODES, WEIGHTS = np.polynomial.legendre.leggauss(96)


@dataclass(frozen=True)
class Body:
    """A solar-system body as a disc: radius (km), brightness temperature (K)
    at frequencies (GHz), and where they come from."""

    name: str
    radius_km: float
    frequency_ghz: tuple[float, ...]
    tb_k: tuple[float, ...]
    reference: str

    def brightness_k(self, frequency_ghz: float) -> float:
        """T_b (K) at ``frequency_ghz``: linear in log frequency between the
        listed points, the nearest end's value outside them."""
        x = np.log(np.asarray(self.frequency_ghz))
        return float(np.interp(math.log(frequency_ghz), x, np.asarray(self.tb_k)))


def _numbers(e: dict[str, Any], key: str, at: str) -> tuple[float, ...]:
    v = e.get(key)
    if not (
        isinstance(v, list)
        and v
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) and x > 0 for x in v)
    ):
        raise SkyFileError(f"{at}.{key}: expected a list of positive numbers, got {v!r}")
    return tuple(float(x) for x in v)


def parse_bodies(doc: dict[str, Any], where: str) -> tuple[Body, ...]:
    """The bodies of a parsed file; SkyFileError names the entry and the key."""
    entries = doc.get("body")
    if not isinstance(entries, list) or not entries:
        raise SkyFileError(f"{where}: expected [[body]] tables")
    keys = {"name", "radius_km", "frequency_ghz", "tb_k", "reference"}
    out = []
    for i, e in enumerate(entries):
        at = f"{where}: body[{i}]"
        if not isinstance(e, dict) or set(e) != keys:
            got = sorted(e) if isinstance(e, dict) else type(e).__name__
            raise SkyFileError(f"{at}: expected the keys {sorted(keys)}, got {got}")
        name = e["name"]
        if name not in CHAINS or name == "earth":
            raise SkyFileError(f"{at}.name: {name!r} is not one of {', '.join(CHAINS)}")
        radius = e["radius_km"]
        if not isinstance(radius, (int, float)) or isinstance(radius, bool) or radius <= 0:
            raise SkyFileError(f"{at}.radius_km: expected a positive number, got {radius!r}")
        freq, tb = _numbers(e, "frequency_ghz", at), _numbers(e, "tb_k", at)
        if len(freq) != len(tb) or list(freq) != sorted(set(freq)):
            raise SkyFileError(
                f"{at}: frequency_ghz must increase and match tb_k point for point "
                f"({len(freq)} and {len(tb)} values)"
            )
        if not isinstance(e["reference"], str) or not e["reference"].strip():
            raise SkyFileError(f"{at}.reference: every body names where its values come from")
        out.append(Body(name, float(radius), freq, tb, e["reference"]))
    return tuple(out)


def load_bodies() -> tuple[Body, ...]:
    """The bodies shipped (``hil/data/bodies.toml``)."""
    ref = resources.files("baldwin.hil").joinpath("data", BODIES_FILE)
    return parse_bodies(tomllib.loads(ref.read_text(encoding="utf-8")), BODIES_FILE)


@lru_cache(maxsize=1)
def _kernel() -> Any:
    from jplephem.spk import SPK

    path = resources.files("skyfield_data") / "data" / "de421.bsp"
    return SPK.open(str(path))


def _barycentric(name: str, tdb: float) -> FloatArray:
    kernel = _kernel()
    out = np.zeros(3)
    for a, b in CHAINS[name]:
        out = out + np.asarray(kernel[a, b].compute(tdb), np.float64)
    return out / AU_KM


def body_topocentric(
    bodies: tuple[Body, ...] | list[Body], unix_s: float, site: Site
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(azimuth, elevation, apparent radius) in deg of every body at UTC
    ``unix_s`` (s since 1970) from the site, unrefracted (the ICD's ideal frame)."""
    days, frac = divmod(unix_s / 86400.0, 1.0)
    utc1, utc2 = UNIX_EPOCH_JD + days, frac
    tai1, tai2 = erfa.utctai(utc1, utc2)
    tt1, tt2 = erfa.taitt(tai1, tai2)
    astrom, _ = erfa.apco13(
        utc1, utc2, 0.0, math.radians(site.longitude_deg), math.radians(site.latitude_deg),
        site.height_m, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    )  # fmt: skip
    tdb = tt1 + tt2
    # the observer: DE421's Earth plus the site's offset from the geocentre (ERFA's
    # own Earth, eraEpv00, is good to ~5 km: 3 arcsec at the Moon)
    pvb = erfa.epv00(tt1, tt2)[1]
    observer = _barycentric("earth", tdb) + np.asarray(astrom["eb"], np.float64) - pvb[0]
    az, el, radius = [], [], []
    for body in bodies:
        p = _barycentric(body.name, tdb) - observer
        for _ in range(2):  # light time: where the body was when the light left it
            p = _barycentric(body.name, tdb - float(np.linalg.norm(p)) / LIGHT_AU_PER_DAY)
            p = p - observer
        distance_km = float(np.linalg.norm(p)) * AU_KM
        ra, dec = erfa.c2s(p)
        ri, di = erfa.atciq(ra, dec, 0.0, 0.0, 0.0, 0.0, astrom)
        aob, zob, *_ = erfa.atioq(ri, di, astrom)
        az.append(math.degrees(float(aob)) % 360.0)
        el.append(90.0 - math.degrees(float(zob)))
        radius.append(math.degrees(math.asin(min(1.0, body.radius_km / distance_km))))
    return np.array(az), np.array(el), np.array(radius)


def _i0e(x: FloatArray) -> FloatArray:
    """exp(-x) I0(x) for x >= 0 without overflow (the asymptotic series past 30:
    its fourth term is below 1e-7 there)."""
    small = x < 30.0
    out = np.empty_like(x)
    out[small] = np.i0(x[small]) * np.exp(-x[small])
    big = x[~small]
    inv = 1.0 / (8.0 * big)
    out[~small] = (1.0 + inv + 9.0 * inv**2 / 2.0 + 75.0 * inv**3 / 2.0) / np.sqrt(
        2.0 * math.pi * big
    )
    return out


def disc_fraction(d: npt.ArrayLike, radius: float, fwhm: float) -> FloatArray:
    """The fraction of a Gaussian beam of ``fwhm`` inside a disc of ``radius``
    whose centre is ``d`` off the beam's axis (the same angular unit for all three)."""
    ds = np.atleast_1d(np.asarray(d, np.float64))
    s = fwhm / math.sqrt(8.0 * math.log(2.0))
    out = np.zeros_like(ds)
    for i, di in enumerate(ds):
        lo, hi = max(0.0, di - 10.0 * s), min(radius, di + 10.0 * s)
        if hi <= lo:
            continue
        r = 0.5 * (hi - lo) * NODES + 0.5 * (hi + lo)
        x = r * di / (s * s)
        g = (r / (s * s)) * np.exp(-((r - di) ** 2) / (2.0 * s * s)) * _i0e(x)
        out[i] = 0.5 * (hi - lo) * float(np.dot(WEIGHTS, g))
    return np.minimum(out, 1.0)
