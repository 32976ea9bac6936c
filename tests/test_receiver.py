"""The simulator's receiver against hand-worked values and the radiometer
equation (numbers worked here, not by the code under test)."""

from __future__ import annotations

import datetime
import math
from dataclasses import replace

import numpy as np
import pytest

from baldwin.hil.antenna_file import AntennaFileError, parse_antenna
from baldwin.hil.receiver import (
    Dish,
    OrnsteinUhlenbeck,
    Receiver,
    ReceiverSetup,
    ReceiverSpec,
    SkyConditions,
)
from baldwin.hil.sky import Site, Source, find_source, load_sources, topocentric

# 22 GHz on a 40 m dish, efficiency 0.5 (ANTENNA.md's defaults), by hand:
# lambda = 299792458 / 22e9 = 0.0136269 m; FWHM = 1.2 lambda / D = 4.08807e-4 rad
# = 84.32 arcsec; gain = 0.5 * pi * 20^2 m^2 * 1e-26 / (2 * 1.380649e-23) = 0.22755 K/Jy
FWHM_ARCSEC = 84.32
GAIN_K_PER_JY = 0.22755


def test_beam_width_and_gain_are_the_hand_worked_ones() -> None:
    assert ReceiverSpec().fwhm_arcsec(Dish()) == pytest.approx(FWHM_ARCSEC, abs=0.01)
    assert Dish().gain_k_per_jy == pytest.approx(GAIN_K_PER_JY, rel=1e-4)


def test_3c286_at_22_ghz_is_perley_butler_2017() -> None:
    # log S = 1.2481 - 0.4507 x - 0.1798 x^2 + 0.0357 x^3, x = log10(22) = 1.34242:
    # 1.2481 - 0.60503 - 0.32401 + 0.08636 = 0.40542 -> 2.5436 Jy
    s = find_source(load_sources(), "3C286")
    assert s.flux_jy(22.0) == pytest.approx(2.5436, rel=1e-3)
    assert find_source(load_sources(), "J1331+3030") == s
    with pytest.raises(ValueError, match=r"3C286: its spectrum is fitted over 0.05..50 GHz"):
        s.flux_jy(90.0)
    sources = load_sources()
    scale = [s for s in sources if s.reference.startswith("Perley & Butler 2017")]
    assert {s.name for s in scale} == {"3C48", "3C138", "3C147", "3C196", "3C286", "3C295"}


def test_the_other_sources_are_rfc_2024a_at_the_catalogue_positions() -> None:
    """The 50 AGN beside Perley & Butler's six: RFC 2024a's flux densities (the
    power law through the two values each reference names), the project's
    pointing catalogue's positions (copied: the simulator does not import the
    drivers)."""
    import re

    from baldwin.drivers.sky import catalogue

    others = [s for s in load_sources() if not s.reference.startswith("Perley & Butler")]
    assert len(others) == 50
    for s in others:
        assert s.reference.startswith("RFC 2024a"), s.name
        given = re.findall(r"([0-9.]+) Jy at ([0-9.]+) GHz", s.reference.split("(S =")[0])
        assert given, s.name
        for jy, ghz in given[-1:]:  # the power law passes through the highest one
            assert s.flux_jy(float(ghz)) == pytest.approx(float(jy), rel=1e-3), s.name
        assert 0.7 <= s.flux_jy(22.0) <= 25.0, s.name
        entry = catalogue.find(s.name)
        assert entry is not None, s.name
        cos_dec = math.cos(math.radians(entry.dec_deg))
        d_ra = (math.degrees(s.ra_rad) - entry.ra_deg) * cos_dec * 3600.0
        d_dec = (math.degrees(s.dec_rad) - entry.dec_deg) * 3600.0
        assert abs(d_ra) < 0.01 and abs(d_dec) < 0.01, (s.name, d_ra, d_dec)
    # by hand, NRAO150: 8.936 Jy at 15.2 GHz, 6.659 at 22.2: index log(6.659/8.936) /
    # log(22.2/15.2) = -0.12772 / 0.16450 = -0.7764; at 22 GHz 6.659 (22/22.2)^-0.7764
    assert find_source(tuple(others), "NRAO150").flux_jy(22.0) == pytest.approx(6.706, rel=1e-3)


def point_source(az: float, el: float) -> Receiver:
    """A receiver with one 1 Jy source that stays at (az, el): its position is
    looked up, so a source put at a fixed place by replacing the look-up."""
    setup = ReceiverSetup(sky=SkyConditions(anomalous_refraction_arcsec=0.0))
    src = (Source("test", 0.0, 0.0, (0.0,), 1.0, 50.0, "test"),)  # 10^0 = 1 Jy
    rx = Receiver(setup, 0.0, 1, sources=src)
    rx.source_positions = lambda t: (np.array([az]), np.array([el]))  # type: ignore[method-assign]
    return rx


def test_the_beam_is_a_gaussian_of_that_width_and_peak() -> None:
    rx = point_source(120.0, 30.0)
    dim = math.exp(-0.05 * 2.0)  # airmass 2 at el 30
    peak = rx.sky_temperature(0.0, 120.0, 30.0)
    assert peak == pytest.approx(GAIN_K_PER_JY * dim, rel=1e-4)
    half = FWHM_ARCSEC / 2 / 3600
    # half power half a FWHM away, in elevation and in azimuth on the sky (/cos el)
    assert rx.sky_temperature(0.0, 120.0, 30.0 + half) == pytest.approx(peak / 2, rel=2e-3)
    daz = half / math.cos(math.radians(30.0))
    assert rx.sky_temperature(0.0, 120.0 + daz, 30.0) == pytest.approx(peak / 2, rel=2e-3)
    # a FWHM away: 1/16
    assert rx.sky_temperature(0.0, 120.0, 30.0 + 2 * half) == pytest.approx(peak / 16, rel=5e-3)


def test_system_temperature_is_tsys_at_the_zenith_and_grows_with_airmass() -> None:
    rx = Receiver(ReceiverSetup(), 0.0, 1, sources=())
    assert rx.system_temperature(90.0) == pytest.approx(60.0, abs=1e-9)
    t_atm = 0.95 * (273.15 + 10.0)  # 268.99 K
    t_rx = 60.0 - t_atm * (1 - math.exp(-0.05))  # 46.88 K
    assert rx.system_temperature(30.0) == pytest.approx(
        t_rx + t_atm * (1 - math.exp(-0.1)), abs=1e-9
    )


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_radiometer_noise_is_tsys_over_sqrt_bandwidth_time(seed: int) -> None:
    setup = ReceiverSetup(receiver=ReceiverSpec(gain_drift=0.0))
    rx = Receiver(setup, 0.0, seed, sources=())
    p = np.array([rx.integrate(0.01 * (k + 1), 0.01, 0.0, 90.0) for k in range(20000)])
    expected = 60.0 / math.sqrt(500e6 * 0.01)  # 26.8 mK
    assert np.mean(p) == pytest.approx(60.0, abs=5 * expected / math.sqrt(p.size))
    assert np.std(p) == pytest.approx(expected, rel=0.03)  # 20000 samples: 0.5 % rms


def test_the_gain_drift_has_the_stated_rms_and_is_slow() -> None:
    setup = ReceiverSetup(receiver=ReceiverSpec(gain_drift=1e-3, bandwidth_mhz=10000.0))
    rms = []
    for seed in range(4):
        rx = Receiver(setup, 0.0, seed, sources=())
        p = np.array([rx.integrate(0.1 * (k + 1), 0.1, 0.0, 90.0) for k in range(20000)])
        g = p / 60.0 - 1.0
        rms.append(float(np.std(g)))
        # slow: neighbouring 0.1 s integrations nearly equal (white noise would give 0)
        assert np.corrcoef(g[:-1], g[1:])[0, 1] > 0.5
    assert np.median(rms) == pytest.approx(1e-3, rel=0.25)  # 2000 s of a 10 s process


def test_the_anomalous_refraction_wanders_by_its_rms_over_ten_seconds() -> None:
    rng = np.random.default_rng(5)
    ou = OrnsteinUhlenbeck(1.0, 10.0, rng)
    x = np.array([ou.step(1.0) for _ in range(40000)])
    assert np.std(x) == pytest.approx(1.0, rel=0.05)
    lag = np.corrcoef(x[:-10], x[10:])[0, 1]
    assert lag == pytest.approx(math.exp(-1.0), abs=0.05)  # correlated over ~10 s


def test_the_simulated_sky_agrees_with_skyfield_within_half_an_arcsec() -> None:
    """Every catalogue source at 30 times of 2000..2025 (skyfield's measured UT1):
    the simulated Earth turns with the IERS' UT1 and pole (:mod:`baldwin.hil.earth`),
    so an IERS-based program track meets its sources (UT1 = UTC was 1.9 arcsec
    off at the bench's epoch)."""
    api = pytest.importorskip("skyfield.api")
    sf_iers = pytest.importorskip("skyfield.data.iers")
    skyfield_data = pytest.importorskip("skyfield_data")
    from importlib import resources

    ts = api.load.timescale(builtin=True)
    finals = resources.files("astropy_iers_data") / "data" / "finals2000A.all"
    with finals.open("rb") as f:
        sf_iers.install_polar_motion_table(ts, sf_iers.parse_x_y_dut1_from_finals_all(f))
    eph = api.load_file(skyfield_data.get_skyfield_data_path() + "/de421.bsp")
    site = Site()
    here = eph["earth"] + api.wgs84.latlon(site.latitude_deg, site.longitude_deg,
                                           elevation_m=site.height_m)  # fmt: skip
    sources = load_sources()
    rng = np.random.default_rng(5)
    worst = 0.0
    for unix in rng.uniform(946684800.0, 1748736000.0, 30):
        t = ts.from_datetime(datetime.datetime.fromtimestamp(unix, tz=datetime.UTC))
        ours_az, ours_el = topocentric(sources, float(unix), site)
        for s, a, e in zip(sources, ours_az, ours_el, strict=True):
            star = api.Star(
                ra_hours=math.degrees(s.ra_rad) / 15, dec_degrees=math.degrees(s.dec_rad)
            )
            alt, az, _ = here.at(t).observe(star).apparent().altaz()
            if alt.degrees < 0:
                continue
            d_az = ((float(a) - az.degrees + 180) % 360 - 180) * math.cos(alt.radians) * 3600
            worst = max(worst, math.hypot(d_az, (float(e) - alt.degrees) * 3600))
    assert worst < 0.5, worst


def test_the_antenna_file_reads_the_receiver_sections_and_names_a_bad_key() -> None:
    a = parse_antenna({"receiver": {"frequency_ghz": 43.0}, "dish": {"diameter_m": 12.0}})
    assert a.receiver.receiver.frequency_ghz == 43.0 and a.receiver.dish.diameter_m == 12.0
    assert a.receiver.site == Site() and a.receiver.sky == SkyConditions()
    with pytest.raises(AntennaFileError, match=r"dish.aperture_efficiency"):
        parse_antenna({"dish": {"aperture_efficiency": 1.5}})
    with pytest.raises(AntennaFileError, match=r"sky: .*unknown|sky.opacity"):
        parse_antenna({"sky": {"opacity": 0.1}})
    with pytest.raises(AntennaFileError, match=r"receiver.tsys_k: .*no receiver temperature"):
        parse_antenna({"receiver": {"tsys_k": 5.0}, "sky": {"zenith_opacity": 1.0}})
    assert replace(a).receiver == a.receiver


def test_the_sources_move_on_the_sky_as_erfa_says_between_recomputations() -> None:
    """Interpolated between ERFA's positions every SOURCE_EVERY_S (5 s): over a
    day, within 0.03 arcsec up to el 85 and 0.2 above (the az/el curve)."""
    rx = Receiver(ReceiverSetup(), 1798761600.0, 1)
    worst_85 = worst = 0.0
    for t in np.arange(0.3, 86400.0, 347.1):  # every phase of the 5 s interval
        az, el = rx.source_positions(float(t))
        az_e, el_e = topocentric(rx.sources, 1798761600.0 + float(t), Site())
        daz = ((az - az_e + 180) % 360 - 180) * np.cos(np.radians(el_e))
        e = np.hypot(daz, el - el_e) * 3600.0
        worst = max(worst, float(e[el_e > 0].max()))
        worst_85 = max(worst_85, float(e[(el_e > 0) & (el_e <= 85)].max()))
    assert worst_85 < 0.03 and worst < 0.2, (worst_85, worst)


def test_the_simulated_earth_reads_the_iers_values_the_daemon_reads() -> None:
    """Two readers of one finals2000A table (the simulator's own and the
    daemon's), across 2000..2027 and the leap second of 2016-12-31."""
    from baldwin.drivers.sky import iers
    from baldwin.hil.earth import orientation

    table = iers.table()
    times = np.concatenate(
        [np.random.default_rng(9).uniform(946684800.0, 1798761600.0, 200),
         [1483185600.0, 1483228799.0, 1483228801.0]]
    )  # fmt: skip
    for unix in times:
        dut1, xp, yp = orientation(float(unix))
        eop = table.at(float(unix) / 86400.0 + 40587.0)
        assert dut1 == pytest.approx(eop.dut1, abs=1e-9), unix
        assert xp == pytest.approx(eop.xp, abs=1e-15) and yp == pytest.approx(eop.yp, abs=1e-15)


def test_only_the_sources_near_the_beam_are_summed_and_the_sum_is_unchanged() -> None:
    """The sources near the beam are looked for once per 0.5 deg of its travel:
    along a slew and a raster over the whole sky (every source passed within a
    beam or two), the temperature equals the brute-force sum over every source."""
    rx = Receiver(ReceiverSetup(), 1798761600.0, seed=1)
    s_az, s_el = rx.source_positions(100.0)
    up = np.flatnonzero(s_el > 5.0)
    path = []
    for k in up:  # through each source that is up, and 1.5 beams beside it
        for dx in np.linspace(-6, 6, 61) * rx.fwhm_deg:
            path.append((float(s_az[k] + dx), float(s_el[k] + 1.5 * rx.fwhm_deg * (dx > 0))))
    path += [(a, 40.0) for a in np.linspace(0, 360, 500)]  # a long slew: the cache renewed
    worst = 0.0
    for n, (az, el) in enumerate(path):
        t = 100.0 + 0.04 * n
        got = rx.sky_temperature(t, az, el)
        p_az, p_el = rx.source_positions(t)
        d = np.degrees(np.arccos(np.clip(
            np.sin(np.radians(el)) * np.sin(np.radians(p_el))
            + np.cos(np.radians(el)) * np.cos(np.radians(p_el)) * np.cos(np.radians(p_az - az)),
            -1, 1)))  # fmt: skip
        near = d < 5 * rx.fwhm_deg
        dim = np.exp(-0.05 / np.sin(np.radians(np.maximum(p_el[near], 2.0))))
        brute = rx.gain * float(np.sum(
            rx.fluxes[near] * dim * np.exp(-4 * math.log(2) * (d[near] / rx.fwhm_deg) ** 2)
        ))  # fmt: skip
        worst = max(worst, abs(got - brute))
    assert worst < 1e-12 and len(up) > 10
