"""The simulator's Sun, Moon and planets as discs: the beam-disc overlap
against a brute-force integration on a grid, the positions and sizes against
skyfield, the antenna temperatures against hand-worked values, and a
cross-scan across Jupiter showing the disc's broadening."""

from __future__ import annotations

import datetime as dt
import math
import warnings

import numpy as np
import pytest

from baldwin.drivers.pointing.crossscan import fit_pass
from baldwin.hil.bodies import body_topocentric, disc_fraction, load_bodies, parse_bodies
from baldwin.hil.receiver import Receiver, ReceiverSetup
from baldwin.hil.sky import Site, SkyFileError

BEAM = 84.3  # arcsec: 1.2 lambda/D at 22 GHz on 40 m
EPOCH = dt.datetime(2026, 1, 10, 0, 0, tzinfo=dt.UTC).timestamp()
"""Jupiter at opposition (46.6 arcsec across); Venus near superior conjunction."""
NOON = dt.datetime(2026, 6, 21, 12, 12, tzinfo=dt.UTC).timestamp()
BODIES = {b.name: b for b in load_bodies()}


def grid_fraction(d: float, radius: float, fwhm: float) -> float:
    """The beam's integral over the disc by brute force: a fine Cartesian grid
    over the disc, the normalised Gaussian summed (no Bessel, no quadrature)."""
    s = fwhm / math.sqrt(8.0 * math.log(2.0))
    lo, hi = max(-radius, d - 9 * s), min(radius, d + 9 * s)  # x range that matters
    n = 1500
    x = np.linspace(lo, hi, n)
    y = np.linspace(-min(radius, 9 * s), min(radius, 9 * s), n)
    xx, yy = np.meshgrid(x, y)
    inside = xx**2 + yy**2 <= radius**2
    g = np.exp(-((xx - d) ** 2 + yy**2) / (2 * s * s)) / (2 * math.pi * s * s)
    return float(np.sum(g * inside) * (x[1] - x[0]) * (y[1] - y[0]))


@pytest.mark.parametrize(
    ("d", "radius"),
    [(0.0, 22.5), (30.0, 22.5), (60.0, 30.0), (100.0, 30.0), (0.0, 200.0), (950.0, 960.0),
     (960.0, 960.0), (1000.0, 960.0)],
)  # fmt: skip
def test_disc_fraction_against_a_grid(d: float, radius: float) -> None:
    ours = float(disc_fraction(d, radius, BEAM)[0])
    assert ours == pytest.approx(grid_fraction(d, radius, BEAM), abs=2e-3, rel=5e-3)


def test_disc_fraction_closed_forms() -> None:
    s = BEAM / math.sqrt(8 * math.log(2))
    # on axis: 1 - exp(-R^2 / 2 s^2); a small disc: its area times the beam's peak
    for radius in (5.0, 22.5, 80.0):
        on = float(disc_fraction(0.0, radius, BEAM)[0])
        assert on == pytest.approx(1 - math.exp(-(radius**2) / (2 * s * s)), rel=1e-9)
    small = float(disc_fraction(40.0, 0.5, BEAM)[0])
    peak = math.exp(-(40.0**2) / (2 * s * s)) / (2 * math.pi * s * s)
    assert small == pytest.approx(math.pi * 0.25 * peak, rel=1e-4)
    # the Sun's disc on the beam: all of it, and no overflow in the Bessel function
    assert float(disc_fraction(0.0, 960.0, BEAM)[0]) == pytest.approx(1.0, abs=1e-12)
    assert float(disc_fraction(959.0, 960.0, BEAM)[0]) == pytest.approx(0.5, abs=0.02)
    assert float(disc_fraction(2000.0, 960.0, BEAM)[0]) == 0.0


def test_positions_and_sizes_against_skyfield() -> None:
    api = pytest.importorskip("skyfield.api")
    skyfield_data = pytest.importorskip("skyfield_data")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ts = api.load.timescale(builtin=True)
        eph = api.Loader(skyfield_data.get_skyfield_data_path())("de421.bsp")
    site = Site()
    here = eph["earth"] + api.wgs84.latlon(site.latitude_deg, site.longitude_deg, site.height_m)
    names = {"sun": "sun", "moon": "moon", "venus": "venus", "mars": "mars",
             "jupiter": "jupiter barycenter", "saturn": "saturn barycenter"}  # fmt: skip
    bodies = tuple(BODIES[n] for n in names)
    az, el, radius = body_topocentric(bodies, EPOCH, site)
    t = ts.from_datetime(dt.datetime.fromtimestamp(EPOCH, dt.UTC))
    for i, (name, key) in enumerate(names.items()):
        app = here.at(t).observe(eph[key]).apparent()
        alt, saz, dist = app.altaz()
        daz = ((az[i] - saz.degrees + 180) % 360 - 180) * math.cos(math.radians(alt.degrees))
        off = math.hypot(daz, el[i] - alt.degrees) * 3600.0
        # skyfield uses UT1 from IERS, the simulator UT1 = UTC: DUT1 < 0.9 s is at most
        # 13.5 arcsec of the Earth's rotation
        assert off < 15.0, (name, off)
        r = math.degrees(math.asin(BODIES[name].radius_km / dist.km))
        assert radius[i] == pytest.approx(r, rel=1e-5), name


def setup_receiver() -> Receiver:
    return Receiver(ReceiverSetup(), EPOCH, seed=1, sources=())


def test_jupiter_on_axis_is_the_hand_worked_temperature() -> None:
    rx = setup_receiver()
    jup = (BODIES["jupiter"],)
    rx.bodies, rx.brightness = jup, np.array([jup[0].brightness_k(22.0)])
    rx._body_cache = None
    baz, bel, rad = rx.body_positions(0.0)
    # by hand: eta_mb = eta_a (pi/4) (1.2^2) pi / (4 ln 2) = 0.5 x 1.28151 = 0.64076; T_b at
    # 22 GHz below the file's first point (22.8 GHz): 136.2 K; the beam's fraction on the
    # disc 1 - exp(-R^2 / 2 s^2), s = 84.33 / 2.35482 arcsec (the receiver's own FWHM)
    eta = 0.5 * math.pi / 4 * 1.44 * math.pi / (4 * math.log(2))
    assert rx.eta_mb == pytest.approx(eta, rel=1e-9)
    s = rx.fwhm_deg / math.sqrt(8 * math.log(2))
    frac = 1 - math.exp(-(rad[0] ** 2) / (2 * s * s))
    dim = math.exp(-0.05 / math.sin(math.radians(max(bel[0], 2.0))))
    expected = eta * 136.2 * frac * dim
    got = rx.sky_temperature(0.0, float(baz[0]), float(bel[0]))
    assert got == pytest.approx(expected, rel=1e-6)
    print(f"Jupiter {2 * rad[0] * 3600:.1f} arcsec across: {got:.2f} K on axis")
    assert 5.0 < got < 20.0  # a 30-50 arcsec disc of 136 K in an 84 arcsec beam
    # a small disc is its flux density through the point-source gain:
    # S = 2 k T_b Omega / lambda^2 (Rayleigh-Jeans), T_A = G S
    lam = 299792458.0 / 22e9
    omega = math.pi * math.radians(rad[0]) ** 2
    flux = 2 * 1.380649e-23 * 136.2 * omega / lam**2 / 1e-26
    point = rx.gain * flux * dim
    x = rad[0] ** 2 / (2 * s * s)
    assert got == pytest.approx(point * (1 - math.exp(-x)) / x, rel=1e-4)  # the disc's size


def test_a_disc_larger_than_the_beam_saturates_and_the_sun_is_finite() -> None:
    rx = setup_receiver()
    names = [b.name for b in rx.bodies]
    baz, bel, rad = rx.body_positions(0.0)
    m = names.index("moon")
    moon = rx.sky_temperature(0.0, float(baz[m]), float(bel[m]))
    dim = math.exp(-0.05 / math.sin(math.radians(max(bel[m], 2.0))))
    assert moon == pytest.approx(rx.eta_mb * 220.0 * dim, rel=1e-6)
    # the Sun at noon at Yebes on the solstice (73 deg up)
    rx = Receiver(ReceiverSetup(), NOON, seed=1, sources=())
    baz, bel, rad = rx.body_positions(0.0)
    k = names.index("sun")
    sun = rx.integrate(0.01, 0.01, float(baz[k]), float(bel[k]))
    assert math.isfinite(sun) and bel[k] > 70.0
    # by hand: eta_mb 0.64076 x 11100 K (the quiet Sun at 22 GHz) x exp(-0.05 / sin 73)
    # = 6756 K, on a 60 K system at the zenith; the radiometer noise 1e-4 of it
    dim = math.exp(-0.05 / math.sin(math.radians(bel[k])))
    hand = 0.5 * math.pi / 4 * 1.44 * math.pi / (4 * math.log(2)) * 11100.0 * dim
    assert sun == pytest.approx(hand + rx.system_temperature(float(bel[k])), rel=2e-3)
    assert sun > 6000.0
    # a beam off the limb by 5 beams sees nothing of it
    off = rx.sky_temperature(0.0, float(baz[k]), float(bel[k] + rad[k] + 5 * rx.fwhm_deg))
    assert off < 1e-6


def broadened_width(radius: float, fwhm: float) -> float:
    """The FWHM of the disc convolved with the beam along a line through its
    centre, from the grid integration (not the module's quadrature)."""
    xs = np.linspace(0.0, radius + 2 * fwhm, 400)
    prof = np.array([grid_fraction(x, radius, fwhm) for x in xs[::8]])
    half = 0.5 * prof[0]
    return 2.0 * float(np.interp(-half, -prof, xs[::8]))


def test_a_cross_scan_on_jupiter_is_broadened_by_its_disc() -> None:
    rx = setup_receiver()
    names = [b.name for b in rx.bodies]
    j = names.index("jupiter")
    fits = []
    for seed, axis in ((1, "az"), (2, "el")):
        rx = Receiver(ReceiverSetup(), EPOCH, seed=seed, sources=())
        xs, ps = [], []
        t = 0.0
        for x in np.linspace(-2.5 * BEAM, 2.5 * BEAM, 1000):
            t += 0.01
            baz, bel, rad = rx.body_positions(t - 0.005)
            az, el = float(baz[j]), float(bel[j])
            if axis == "az":
                az += x / 3600.0 / math.cos(math.radians(el))
            else:
                el += x / 3600.0
            xs.append(x)
            ps.append(rx.integrate(t, 0.01, az, el))
        fits.append(fit_pass(axis, xs, ps, BEAM))
    radius_arcsec = float(rad[j]) * 3600.0
    expected = broadened_width(radius_arcsec, rx.fwhm_deg * 3600.0)
    print(f"Jupiter R {radius_arcsec:.1f} arcsec: widths {[f.width for f in fits]}, {expected:.2f}")
    for f in fits:
        assert f.rejected is None, f.rejected  # the disc explains the width: not rejected
        assert f.width > rx.fwhm_deg * 3600.0 * 1.03  # 46 arcsec: +5 %
        assert f.width == pytest.approx(expected, rel=0.015)
        assert abs(f.offset) < 1.5  # the wander (1 arcsec rms) and the noise


def test_the_bodies_file_is_checked() -> None:
    good = {"name": "venus", "radius_km": 6051.8, "frequency_ghz": [5.0, 22.0],
            "tb_k": [700.0, 520.0], "reference": "Butler et al. 2001"}  # fmt: skip
    assert parse_bodies({"body": [good]}, "f")[0].brightness_k(10.0) == pytest.approx(
        700.0 + (520.0 - 700.0) * math.log(2.0) / math.log(4.4)
    )
    for change, words in (
        ({"name": "vulcan"}, r"body\[0\]\.name: .vulcan. is not one of"),
        ({"tb_k": [700.0]}, "match tb_k"),
        ({"reference": " "}, "names where its values come from"),
        ({"radius_km": -1.0}, "radius_km: expected a positive number"),
    ):
        with pytest.raises(SkyFileError, match=words):
            parse_bodies({"body": [{**good, **change}]}, "f")
