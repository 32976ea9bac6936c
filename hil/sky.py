"""The simulator's sky: compact radio sources where they are, seen from the site.

The catalogue (``hil/data/sources.toml``) gives each source's J2000 (ICRS)
position and its flux-density spectrum (Perley & Butler 2017's polynomials in
log frequency); :func:`load_sources` reads it, every key checked.
:func:`topocentric` puts a source on the sky of the site with ERFA
(``eraAtco13``: ICRS -> observed, precession-nutation, annual and diurnal
aberration, light deflection) with the refraction left out (pressure 0): the
simulator's atmosphere bends the beam itself (:mod:`.refraction`).

The simulator's sky is its own truth: UT1 is taken as UTC and the pole as the
CIP (DUT1 = 0, no polar motion), so its positions differ from an IERS-based
ephemeris' by up to 0.9 s of Earth rotation (13 arcsec at the equator); a test
that points at it computes the program track from this module.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import erfa
import numpy as np
import numpy.typing as npt

SOURCES_FILE = "sources.toml"
UNIX_EPOCH_JD = 2440587.5
"""Julian date of 1970-01-01T00:00:00 UTC."""


class SkyFileError(ValueError):
    """A source catalogue that is not what this module reads (file and key named)."""


@dataclass(frozen=True)
class Site:
    """Where the antenna stands (ANTENNA.md [site]): geodetic latitude and
    longitude (deg, east positive) and height (m, WGS84); default Yebes 40 m."""

    latitude_deg: float = 40.5247
    longitude_deg: float = -3.0869
    height_m: float = 980.0


@dataclass(frozen=True)
class Source:
    """A compact radio source: J2000 position (rad) and spectrum
    (log10 S/Jy = sum a_k log10(nu/GHz)^k, valid fmin..fmax GHz)."""

    name: str
    ra_rad: float
    dec_rad: float
    coefficients: tuple[float, ...]
    fmin_ghz: float
    fmax_ghz: float
    reference: str
    alias: str = ""

    def flux_jy(self, frequency_ghz: float) -> float:
        """Flux density (Jy) at ``frequency_ghz`` (GHz); ValueError outside the fit's range."""
        if not self.fmin_ghz <= frequency_ghz <= self.fmax_ghz:
            raise ValueError(
                f"source {self.name}: its spectrum is fitted over {self.fmin_ghz:g}.."
                f"{self.fmax_ghz:g} GHz, not {frequency_ghz:g} GHz"
            )
        x = math.log10(frequency_ghz)
        return float(10.0 ** sum(a * x**k for k, a in enumerate(self.coefficients)))


def _sexagesimal(text: object, hours: bool, where: str) -> float:
    """'HH:MM:SS.s' (hours) or '+DD:MM:SS.s' (deg) -> radians."""
    if not isinstance(text, str) or text.count(":") != 2:
        raise SkyFileError(f"{where}: expected 'HH:MM:SS.s' or '+DD:MM:SS.s', got {text!r}")
    sign = -1.0 if text.strip().startswith("-") else 1.0
    try:
        a, b, c = (abs(float(p)) for p in text.strip().lstrip("+-").split(":"))
    except ValueError:
        raise SkyFileError(f"{where}: not sexagesimal: {text!r}") from None
    if b >= 60 or c >= 60 or a >= (24 if hours else 91):
        raise SkyFileError(f"{where}: out of range: {text!r}")
    value = sign * (a + b / 60.0 + c / 3600.0)
    return math.radians(value * 15.0 if hours else value)


def parse_sources(doc: dict[str, Any], where: str) -> tuple[Source, ...]:
    """The sources of a parsed catalogue; SkyFileError names the entry and key."""
    entries = doc.get("source")
    if not isinstance(entries, list) or not entries:
        raise SkyFileError(f"{where}: expected [[source]] tables")
    out = []
    keys = {"name", "alias", "ra", "dec", "coefficients", "fmin_ghz", "fmax_ghz", "reference"}
    for i, e in enumerate(entries):
        at = f"{where}: source[{i}]"
        if not isinstance(e, dict):
            raise SkyFileError(f"{at}: expected a table")
        unknown = sorted(set(e) - keys)
        missing = sorted(keys - {"alias"} - set(e))
        if unknown or missing:
            raise SkyFileError(f"{at}: unknown keys {unknown}, missing {missing}")
        coefficients = e["coefficients"]
        if not (
            isinstance(coefficients, list)
            and coefficients
            and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in coefficients)
        ):
            raise SkyFileError(f"{at}.coefficients: expected a list of numbers")
        if not isinstance(e["reference"], str) or not e["reference"].strip():
            raise SkyFileError(f"{at}.reference: every source names where its values come from")
        out.append(
            Source(
                str(e["name"]),
                _sexagesimal(e["ra"], True, f"{at}.ra"),
                _sexagesimal(e["dec"], False, f"{at}.dec"),
                tuple(float(c) for c in coefficients),
                float(e["fmin_ghz"]),
                float(e["fmax_ghz"]),
                e["reference"],
                str(e.get("alias", "")),
            )
        )
    return tuple(out)


def load_sources(path: str | Path | None = None) -> tuple[Source, ...]:
    """The catalogue at ``path`` (default: the one shipped, ``hil/data/sources.toml``)."""
    if path is None:
        ref = resources.files("baldwin.hil").joinpath("data", SOURCES_FILE)
        return parse_sources(tomllib.loads(ref.read_text(encoding="utf-8")), SOURCES_FILE)
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise SkyFileError(f"{p}: cannot read the source catalogue: {err}") from err
    return parse_sources(doc, str(p))


def find_source(sources: tuple[Source, ...], name: str) -> Source:
    """The source called ``name`` (or its alias), case-insensitive; KeyError lists them."""
    for s in sources:
        if name.lower() in (s.name.lower(), s.alias.lower()):
            return s
    raise KeyError(f"no source {name!r} in the sky: {', '.join(s.name for s in sources)}")


FloatArray = npt.NDArray[np.float64]


def topocentric(
    sources: tuple[Source, ...] | list[Source], unix_s: float, site: Site
) -> tuple[FloatArray, FloatArray]:
    """(azimuth, elevation) in deg of every source at UTC ``unix_s`` (s since
    1970, UTC), from the site, unrefracted: azimuth from north through east
    in 0..360, elevation above the horizon (the ICD's ideal frame, before the
    atmosphere)."""
    days, frac = divmod(unix_s / 86400.0, 1.0)
    utc1, utc2 = UNIX_EPOCH_JD + days, frac
    ra = np.array([s.ra_rad for s in sources])
    dec = np.array([s.dec_rad for s in sources])
    zero = np.zeros_like(ra)
    aob, zob, *_ = erfa.atco13(
        ra,
        dec,
        zero,
        zero,
        zero,
        zero,
        utc1,
        utc2,
        0.0,
        math.radians(site.longitude_deg),
        math.radians(site.latitude_deg),
        site.height_m,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        1.0,
    )
    return np.degrees(aob) % 360.0, 90.0 - np.degrees(zob)
