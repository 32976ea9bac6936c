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


def test_the_other_sources_are_the_pointing_catalogue_at_indicative_fluxes() -> None:
    """The 25 AGN beside Perley & Butler's six: the project's pointing
    catalogue's positions (copied: the simulator does not import the
    drivers), a flat spectrum of an indicative 1..20 Jy, said as such."""
    from baldwin.drivers.sky import catalogue

    others = [s for s in load_sources() if not s.reference.startswith("Perley & Butler")]
    assert len(others) == 25
    for s in others:
        assert s.reference.startswith("indicative"), s.name
        assert 1.0 <= s.flux_jy(22.0) <= 20.0 and s.flux_jy(5.0) == s.flux_jy(43.0)
        entry = catalogue.find(s.name)
        assert entry is not None, s.name
        cos_dec = math.cos(math.radians(entry.dec_deg))
        d_ra = (math.degrees(s.ra_rad) - entry.ra_deg) * cos_dec * 3600.0
        d_dec = (math.degrees(s.dec_rad) - entry.dec_deg) * 3600.0
        assert abs(d_ra) < 0.01 and abs(d_dec) < 0.01, (s.name, d_ra, d_dec)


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


def test_topocentric_agrees_with_skyfield_to_the_ut1_it_leaves_out() -> None:
    skyfield = pytest.importorskip("skyfield.api")
    ts = skyfield.load.timescale(builtin=True)
    planets = pytest.importorskip("skyfield_data")
    eph = skyfield.load_file(planets.get_skyfield_data_path() + "/de421.bsp")
    site = Site()
    here = eph["earth"] + skyfield.wgs84.latlon(site.latitude_deg, site.longitude_deg,
                                                elevation_m=site.height_m)  # fmt: skip
    s = find_source(load_sources(), "3C286")
    unix = 1798761600.0 + 6 * 3600
    t = ts.from_datetime(datetime.datetime.fromtimestamp(unix, tz=datetime.UTC))
    star = skyfield.Star(ra_hours=math.degrees(s.ra_rad) / 15, dec_degrees=math.degrees(s.dec_rad))
    alt, az, _ = here.at(t).observe(star).apparent().altaz()
    ours_az, ours_el = topocentric((s,), unix, site)
    # the simulator takes UT1 = UTC: |DUT1| < 0.9 s is < 13.5 arcsec of rotation
    d_az = (float(ours_az[0]) - az.degrees) * math.cos(alt.radians) * 3600
    d_el = (float(ours_el[0]) - alt.degrees) * 3600
    assert math.hypot(d_az, d_el) < 14.0, (d_az, d_el)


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
    rx = Receiver(ReceiverSetup(), 1798761600.0, 1)
    for t in (0.0, 0.37, 0.99, 1.5):
        az, el = rx.source_positions(t)
        az_e, el_e = topocentric(rx.sources, 1798761600.0 + t, Site())
        daz = ((az - az_e + 180) % 360 - 180) * np.cos(np.radians(el_e)) * 3600
        assert np.max(np.abs(daz)) < 1e-3 and np.max(np.abs(el - el_e)) * 3600 < 1e-3
