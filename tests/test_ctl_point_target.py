"""``ctl point TARGET`` end to end across processes: ``baldwin sim`` (its
receiver and sky), ``baldwin daemon`` and ``baldwin ctl point``, each its own
process. The daemon tracks the target it is given (the status' ``sky``
names it) and the offsets found are judged against the simulator's truth.

The truth, from outside the code under test: the simulator's geometry
(``Antenna.encoder_for`` of the simulator's own sky position: where the axes
must truly be for the beam to lie on the source) and its side channel (where
they truly are), and the daemon's status (where its ideal frame puts the
antenna and the track). The beam lies on the source when the axes are at
``N``; the daemon, seeing the antenna at ``ideal`` while the track is at
``target``, must find the offset

    x0 = (N - true) + (ideal - target)     (azimuth times cos el: on the sky)

within its stated uncertainty. This holds whatever the daemon's corrections
and whatever its astrometry's difference from the simulator's (DUT1 = 0 in
the simulator: :mod:`baldwin.hil.sky`).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from baldwin.drivers.pointing.weather import acu_refraction
from baldwin.drivers.sky import catalogue
from baldwin.hil.antenna_file import load_antenna
from baldwin.hil.bodies import body_topocentric, load_bodies
from baldwin.hil.sky import Site, load_sources, topocentric

from .support.stack import Stack
from .support.waits import wait_until
from .test_ctl_point import LOAD_FAULTS, truth

pytestmark = pytest.mark.timeout(900)
ANTENNA = """
[axes]
az_zero = 20.0
el_zero = -15.0
collimation = 10.0
[atmosphere]
pressure_hpa = 912.0
temperature_c = 8.0
relative_humidity = 0.5
"""
STARTUP_S = 2.0
"""The simulator's start, roughly (s): its --epoch is this after now, so its
sky's clock and the daemon's agree to about a second (the test does not
depend on it: the truth below uses the simulator's own clock)."""


SOURCE = "3C286"
"""In the simulator's sky and in the daemon's catalogue (by that name)."""
PLANET = "jupiter"
"""A disc in the simulator's sky (``hil/data/bodies.toml``) and a body to the
daemon: the simulator's own DE421 positions are the truth."""
START = (100.0, 45.0)
"""Where the simulator's axes start (deg, encoder frame)."""


def catalogue_name(target: str) -> str:
    """``target``'s name in the daemon's status: a body's own, a catalogue
    source's J2000 name (3C286 an alias)."""
    if target == PLANET:
        return target
    found = catalogue.find(target)
    assert found is not None
    return found.name


def sky_position(target: str, when: float, site: Site) -> tuple[float, float]:
    """Where the simulator's sky puts ``target`` (SOURCE or PLANET) at UTC
    ``when`` (Unix s): ideal az, el (deg, unrefracted)."""
    if target == PLANET:
        body = [b for b in load_bodies() if b.name == target]
        (az,), (el,), _ = body_topocentric(body, when, site)
    else:
        (az,), (el,) = topocentric([s for s in load_sources() if s.name == target], when, site)
    return float(az), float(el)


def longitude_for(when: float, up: bool, target: str = SOURCE) -> float:
    """A longitude (deg, at the default site's latitude) where ``target`` is, at
    ``when`` (Unix s): ``up``, rising through 40..60 deg nearest the axes'
    start (a short slew, whatever the hour the suite runs); else 20 deg below
    the horizon."""
    best, far = 0.0, 1e9
    for lon in np.arange(-180.0, 180.0, 0.5):
        site = Site(longitude_deg=float(lon))
        az, el = sky_position(target, when, site)
        if not up:
            if abs(el + 20.0) < far:
                best, far = float(lon), abs(el + 20.0)
            continue
        _, later = sky_position(target, when + 60.0, site)
        d = math.hypot((az - START[0]) * math.cos(math.radians(el)), el - START[1])
        if 40.0 < el < 60.0 and later > el and d < far:
            best, far = float(lon), d
    return best


def site_toml(lon: float) -> str:
    return f"[site]\nlatitude_deg = {Site().latitude_deg}\nlongitude_deg = {lon}\n"


def open_stack(tmp: Path, seed: int, target: str) -> tuple[Stack, float, Path]:
    lon = longitude_for(time.time() + 60.0, up=True, target=target)
    antenna = tmp / "antenna.toml"
    antenna.write_text(ANTENNA + site_toml(lon))
    side = tmp / "truth.sock"
    epoch = time.time() + STARTUP_S
    stack = Stack(
        tmp,
        tango=False,
        duration=900.0,
        extra_config=site_toml(lon),
        sim_args=(
            "--setpoint-timeout", "1.0", "--seed", str(seed), "--antenna", str(antenna),
            "--epoch", f"{epoch:.3f}", "--truth", str(side),
        ),
    )  # fmt: skip
    # the observatory's refraction for the simulator's weather
    r0, b1, b2 = acu_refraction(912.0, 8.0, 0.5)
    answer = stack.request({"cmd": "meteo", "mode": "new", "r0": r0, "b1": b1, "b2": b2})
    assert answer["ok"], answer
    return stack, epoch, side


def sim_clock(side: Path) -> float:
    """Unix wall time at the simulator's t = 0 (s): the fastest of ten answers."""
    best = (1e9, 0.0)
    for _ in range(10):
        before = time.time()
        t = truth(side)["t"]
        after = time.time()
        best = min(best, (after - before, 0.5 * (before + after) - t))
    return best[1]


def ctl_point(stack: Stack, *args: str, timeout: float = 600.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "baldwin", "ctl", "--socket", str(stack.sock), "--json",
         "point", "--session", str(stack.tmp / "session.csv"), *args],
        capture_output=True, text=True, timeout=timeout,
    )  # fmt: skip


def expected_offsets(stack: Stack, side: Path, epoch: float, target: str) -> tuple[float, float]:
    """x0 (arcsec: azimuth on the sky, elevation) from the truth, the median of ten."""

    # the point ends at a station off the track (five points: the off-source one,
    # 5 beams out in azimuth): the axes must be back and settled first, for a slewing
    # axis would make the few ms between the status and the truth arcsec
    def settled() -> bool | None:
        ax = stack.status()["axes"]
        el = ax["el"]["target_deg"]
        d_az = (ax["az"]["ideal_deg"] - ax["az"]["target_deg"]) * math.cos(math.radians(el))
        return (abs(d_az) * 3600 < 10.0 and abs(ax["el"]["ideal_deg"] - el) * 3600 < 10.0) or None

    wait_until(settled, 60.0, "the axes back on the track")
    time.sleep(2.0)
    model = load_antenna(stack.tmp / "antenna.toml")
    site = model.receiver.site
    out = []
    for _ in range(10):
        before = truth(side)
        status = stack.status()
        after = truth(side)
        t = {k: 0.5 * (before[k] + after[k]) for k in ("t", "az", "el")}
        sky_az, sky_el = sky_position(target, epoch + t["t"], site)
        n_az, n_el = model.encoder_for(float(sky_az), float(sky_el))
        ax = status["axes"]
        d_az = (n_az - t["az"] + ax["az"]["ideal_deg"] - ax["az"]["target_deg"] + 180) % 360 - 180
        d_el = n_el - t["el"] + ax["el"]["ideal_deg"] - ax["el"]["target_deg"]
        out.append((d_az * math.cos(math.radians(sky_el)) * 3600.0, d_el * 3600.0))
        time.sleep(0.1)
    e_az, e_el = np.median(np.array(out), axis=0)
    return float(e_az), float(e_el)


def point_target(tmp: Path, seed: int, pattern: str, target: str = SOURCE) -> dict[str, Any]:
    stack, epoch, side = open_stack(tmp, seed, target)
    try:
        for attempt in range(3):
            status = stack.status()
            if status["fault"] is not None:
                # a fault of the machine's load is not what this test measures
                print(f"attempt {attempt}: a fault of the load, reset: {status['fault']}")
                assert any(w in status["fault"]["reason"] for w in LOAD_FAULTS), status
                assert stack.request({"cmd": "reset"})["ok"]
                time.sleep(1.0)
            out = ctl_point(stack, target, "--pattern", pattern, "--passes", "2")
            if out.returncode == 0 or not any(
                w in out.stderr for w in ("the mode is stop", "a fault is latched")
            ):
                break
        assert out.returncode == 0, out.stderr
        result = json.loads(out.stdout)
        after = stack.status()
        if after["mode"] != "track":
            # a fault of the load after the measurement (the offsets are measured): reset
            # and track again for the truth, said
            print(f"after the point, a fault of the load, reset: {after['fault']}")
            assert after["fault"] is not None, after
            assert any(w in after["fault"]["reason"] for w in LOAD_FAULTS), after["fault"]
            assert stack.request({"cmd": "reset"})["ok"]
            assert stack.request({"cmd": "track", "target": target})["ok"]
            after = stack.status()
        assert after["mode"] == "track"
        assert after["sky"]["target"]["name"] == catalogue_name(target)
        e_az, e_el = expected_offsets(stack, side, epoch, target)
        return {
            "source": target,
            "el": result["el_deg"],
            "sim_clock_minus_epoch_s": sim_clock(side) - epoch,
            "expected_az_sky": e_az,
            "expected_el": e_el,
            "measured_az_sky": result["offset_az_sky_arcsec"],
            "measured_el": result["offset_el_arcsec"],
            "sigma_az_sky": result["sigma_az_sky_arcsec"],
            "sigma_el": result["sigma_el_arcsec"],
            "width_az": result["width_arcsec"]["az"],
            "width_el": result["width_arcsec"]["el"],
            "log": out.stderr,
        }
    finally:
        stack.close()


@pytest.mark.slow
@pytest.mark.live
@pytest.mark.parametrize("seed", [3, 4])
def test_point_target_five_points_finds_the_true_offset(tmp_path: Path, seed: int) -> None:
    r = point_target(tmp_path, seed, "five")
    print(json.dumps(r))
    assert "tracking " in r["log"] and "on source" in r["log"]
    # the width is fitted: 84.3 arcsec as the daemon's encoder readings see it (no
    # table: the EIUs' periodic error stretches the scale by up to 2.5 %)
    assert r["width_az"] == pytest.approx(84.3, rel=0.08)
    for axis in ("az_sky", "el"):
        err = r[f"measured_{axis}"] - r[f"expected_{axis}"]
        sigma = r[f"sigma_{axis}"]
        assert 0.0 < sigma < 3.0, (axis, r)
        assert abs(err) < 3.0 * sigma + 0.3, (axis, err, sigma, r)


@pytest.mark.slow
@pytest.mark.live
def test_point_target_cross_finds_the_true_offset(tmp_path: Path) -> None:
    r = point_target(tmp_path, 5, "cross")
    print(json.dumps(r))
    for axis in ("az_sky", "el"):
        err = r[f"measured_{axis}"] - r[f"expected_{axis}"]
        assert abs(err) < 3.0 * r[f"sigma_{axis}"] + 0.3, (axis, err, r)


@pytest.mark.slow
@pytest.mark.live
def test_point_planet_cross_finds_the_true_offset_on_its_disc(tmp_path: Path) -> None:
    """Jupiter, a disc of 30..47 arcsec in the 84 arcsec beam: the daemon tracks
    the body from its own ephemeris, the simulator draws it from DE421 with
    light time, and the offset found is the truth's within its uncertainty."""
    r = point_target(tmp_path, 6, "cross", target=PLANET)
    print(json.dumps(r))
    assert "tracking " in r["log"] and "on source" in r["log"]
    # the disc broadens the beam: sqrt(84.3^2 + ln2 / 2 x D^2) is 86..89 arcsec for
    # D = 30..47 (no table: the EIUs' periodic error stretches the scale by up to 2.5 %)
    for axis in ("az", "el"):
        assert 84.3 * 0.97 < r[f"width_{axis}"] < 89.5 * 1.03, (axis, r)
    for axis in ("az_sky", "el"):
        err = r[f"measured_{axis}"] - r[f"expected_{axis}"]
        assert 0.0 < r[f"sigma_{axis}"] < 3.0, (axis, r)
        assert abs(err) < 3.0 * r[f"sigma_{axis}"] + 0.3, (axis, err, r)


@pytest.fixture(scope="module")
def set_stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    """SOURCE 20 deg below the horizon of the daemon's site."""
    site = site_toml(longitude_for(time.time() + 60.0, up=False))
    s = Stack(
        tmp_path_factory.mktemp("point"),
        tango=False,
        extra_config=site,
        sim_args=("--setpoint-timeout", "1"),
    )
    try:
        yield s
    finally:
        s.close()


def test_point_target_unknown_or_below_the_limit_is_refused_naming_it(set_stack: Stack) -> None:
    before = set_stack.status()["mode"]
    r = ctl_point(set_stack, "NoSuchSource42", timeout=60)
    assert r.returncode == 2 and "NoSuchSource42" in r.stderr, r.stderr
    r = ctl_point(set_stack, SOURCE, timeout=60)
    assert r.returncode == 1, r.stderr
    assert SOURCE in r.stderr and "below the elevation limit" in r.stderr, r.stderr
    assert set_stack.status()["mode"] == before  # nothing was tracked
    assert not (set_stack.tmp / "session.csv").exists()
