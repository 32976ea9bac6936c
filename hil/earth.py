"""The simulated Earth's orientation: UT1-UTC and polar motion as the IERS
measured and predicts them, so that the simulator's sky is the real one.

A pointing computer turns RA/Dec into az/el with the IERS' UT1 and pole; a
simulated sky that took UT1 as UTC would put every source up to 0.9 s of
Earth rotation (13 arcsec at the equator) away from where a correct program
track points, and a pointing session measured on it would fit that as if it
were the antenna's (at the default epoch, 2027-01-01, UT1-UTC is -0.12 s:
1.9 arcsec on the equator).

The table is the IERS Rapid Service's ``finals2000A.all`` as bundled by the
PyPI package ``astropy-iers-data``, read here on its own (the simulator shares
no code with the pointing computer it tests): columns (1-based) MJD 8-15,
x 19-27 and y 38-46 (arcsec), UT1-UTC 59-68 (s). Values are interpolated
linearly between the daily rows; a time outside the table takes its nearest
row (the simulated Earth has to turn somehow: a pointing computer refuses
such a time itself).
"""

from __future__ import annotations

import bisect
import math
from functools import lru_cache
from importlib import resources

ARCSEC_RAD = math.pi / (180.0 * 3600.0)
UNIX_EPOCH_MJD = 40587.0
"""MJD of 1970-01-01T00:00:00 UTC."""


@lru_cache(maxsize=1)
def _rows() -> tuple[list[float], list[float], list[float], list[float]]:
    """MJD, x (rad), y (rad), UT1-UTC (s) of every row that has all four."""
    path = resources.files("astropy_iers_data") / "data" / "finals2000A.all"
    mjd: list[float] = []
    xs: list[float] = []
    ys: list[float] = []
    dut: list[float] = []
    for line in path.read_bytes().decode("ascii", errors="replace").splitlines():
        if len(line) < 68 or not line[58:68].strip() or not line[18:27].strip():
            continue  # the rows past the predictions are blank
        mjd.append(float(line[7:15]))
        xs.append(float(line[18:27]) * ARCSEC_RAD)
        ys.append(float(line[37:46]) * ARCSEC_RAD)
        dut.append(float(line[58:68]))
    if len(mjd) < 2:
        raise RuntimeError(f"{path}: no UT1-UTC rows (expected IERS finals2000A columns)")
    return mjd, xs, ys, dut


def orientation(unix_s: float) -> tuple[float, float, float]:
    """(UT1-UTC s, x rad, y rad) of the pole at UTC ``unix_s`` (s since 1970)."""
    mjd, xs, ys, dut = _rows()
    m = unix_s / 86400.0 + UNIX_EPOCH_MJD
    if m <= mjd[0]:
        return dut[0], xs[0], ys[0]
    if m >= mjd[-1]:
        return dut[-1], xs[-1], ys[-1]
    i = bisect.bisect_right(mjd, m) - 1
    f = (m - mjd[i]) / (mjd[i + 1] - mjd[i])
    step = dut[i + 1] - dut[i]
    if abs(step) > 0.5:  # a leap second at the end of this day: UT1-UTC is 1 s higher
        step -= math.copysign(1.0, step)  # the next row, the day itself runs on smoothly
    return dut[i] + f * step, _lerp(xs, i, f), _lerp(ys, i, f)


def _lerp(values: list[float], i: int, f: float) -> float:
    return values[i] + f * (values[i + 1] - values[i])
