"""``pointing session``'s parts in process: the Halton cells, the choice of
sources (checked against the simulator's own ERFA path and an almanac Sun,
not the code that chose), the load rule on sessions of known content, the
catalogue file's errors, and Ctrl-C's stop."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from baldwin.drivers.errors import PointingError
from baldwin.drivers.pointing.session import Session
from baldwin.drivers.pointing.terms import design
from baldwin.drivers.sky import Site as DriverSite
from baldwin.drivers.sky.session_run import (
    CatalogueSource,
    Choice,
    Limits,
    Pick,
    RunOptions,
    SessionInterrupted,
    choose,
    halton,
    judge,
    observe,
    project_catalogue,
    read_catalogue,
    separation_deg,
)
from baldwin.hil.sky import Site, Source, topocentric

EPOCH = 1798761600.0
"""2027-01-01T00:00:00Z (Unix s)."""
SITE = DriverSite(40.5247, -3.0869, 980.0)


def test_halton_terms_by_hand() -> None:
    assert [halton(i, 2) for i in range(1, 8)] == [0.5, 0.25, 0.75, 0.125, 0.625, 0.375, 0.875]
    assert [halton(i, 3) for i in range(1, 5)] == pytest.approx([1 / 3, 2 / 3, 1 / 9, 4 / 9])
    with pytest.raises(ValueError, match="index >= 1"):
        halton(0, 2)


def almanac_sun(unix: float) -> tuple[float, float]:
    """The Sun's RA, Dec (deg) by the Astronomical Almanac's low-precision
    formulae (0.01 deg, 1950..2050)."""
    n = unix / 86400.0 + 2440587.5 - 2451545.0
    g = math.radians((357.528 + 0.9856003 * n) % 360.0)
    lam = math.radians(280.460 + 0.9856474 * n + 1.915 * math.sin(g) + 0.020 * math.sin(2 * g))
    eps = math.radians(23.439 - 4e-7 * n)
    ra = math.degrees(math.atan2(math.cos(eps) * math.sin(lam), math.cos(lam))) % 360.0
    return ra, math.degrees(math.asin(math.sin(eps) * math.sin(lam)))


def sim_azel(s: CatalogueSource, unix: float) -> tuple[float, float]:
    """Where the simulator's sky (ERFA's atco13, UT1 = UTC) has ``s``."""
    src = Source(s.name, math.radians(s.ra_deg), math.radians(s.dec_deg), (0.0,), 1, 50, "t")
    az, el = topocentric([src], unix, Site())
    return float(az[0]), float(el[0])


def test_the_choice_is_eligible_spread_and_without_repeats() -> None:
    limits = Limits(min_el=20.0, max_el=80.0, sun_deg=30.0, window_s=1800.0)
    catalogue = project_catalogue()
    choice = choose(catalogue, 8, EPOCH, SITE, limits, start=(100.0, 45.0))
    names = [p.source.name for p in choice.picks]
    assert len(names) == 8 == len(set(names))
    sun_ra, sun_dec = almanac_sun(EPOCH)
    sun = CatalogueSource("sun", sun_ra, sun_dec, "")
    for p in choice.picks:
        for t in np.arange(EPOCH, EPOCH + 1801.0, 300.0):
            az, el = sim_azel(p.source, float(t))
            assert 19.95 <= el <= 80.05, (p.source.name, t, el)
        az, el = sim_azel(p.source, EPOCH)
        assert separation_deg(az, el, p.az, p.el) < 0.01  # its position now, as chosen
        s_az, s_el = sim_azel(sun, EPOCH)
        assert separation_deg(az, el, s_az, s_el) > 29.9
    # every source the choice passed over as ineligible is said with a reason,
    # and the rest of the catalogue was eligible: nothing lost between the two
    eligible = len(catalogue) - len(choice.ineligible)
    assert eligible >= 8
    for name, why in choice.ineligible.items():
        assert "below 20" in why or "above 80" in why or "from the Sun" in why, (name, why)
    # spread over the sky: the Halton cells reach every quadrant of azimuth
    # that has an eligible source
    assert len({int(p.az // 90) for p in choice.picks}) >= 3
    # the tour: each next source is the nearest of those left
    here = (100.0, 45.0)
    left = list(choice.picks)
    for p in choice.picks:
        d = [float(separation_deg(here[0], here[1], q.az, q.el)) for q in left]
        assert float(separation_deg(here[0], here[1], p.az, p.el)) == pytest.approx(min(d))
        left.remove(p)
        here = (p.az, p.el)


def test_the_choice_gives_what_is_eligible_and_says_why_not() -> None:
    sun_ra, sun_dec = almanac_sun(EPOCH)
    catalogue = [
        CatalogueSource("south", 10.0, -80.0, "radec x"),  # never rises at 40.5 N
        CatalogueSource("by the sun", sun_ra + 1.0, sun_dec, "radec y"),
        *project_catalogue()[:3],
    ]
    limits = Limits(min_el=-90.0, max_el=90.0, sun_deg=10.0, window_s=600.0)
    choice = choose(catalogue, 10, EPOCH, SITE, Limits(5.0, 85.0, 10.0, 600.0))
    assert "south" in choice.ineligible and "below 5" in choice.ineligible["south"]
    assert len(choice.picks) + len(choice.ineligible) == 5
    # at midnight the Sun is down: over the whole sky, it is the Sun's radius
    all_sky = choose(catalogue, 10, EPOCH, SITE, limits)
    assert "from the Sun" in all_sky.ineligible["by the sun"]
    assert "south" not in all_sky.ineligible and len(all_sky.picks) == 4
    with pytest.raises(PointingError, match="at least 1"):
        choose(catalogue, 0, EPOCH, SITE)


def _session(offsets: tuple[np.ndarray, np.ndarray], az: np.ndarray, el: np.ndarray) -> Session:
    return Session(az, el, offsets[0], offsets[1], np.ones(az.size), "synthetic")


def test_the_load_rule_takes_a_real_model_and_refuses_noise() -> None:
    rng = np.random.default_rng(5)
    az = rng.uniform(0, 360, 16)
    el = np.degrees(np.arcsin(rng.uniform(math.sin(math.radians(15)), 0.99, 16)))
    terms = ("P1", "P2", "P7")
    a_az, a_el = design(az, el, terms)
    coef = np.array([30.0, -12.0, -20.0])
    noise = 1.0
    cos_el = np.cos(np.radians(el))
    off = (
        a_az @ coef + rng.normal(0, noise, 16) / cos_el,
        a_el @ coef + rng.normal(0, noise, 16),
    )
    v = judge(_session(off, az, el), terms)
    # measured: the model's whole error; left-one-out: the noise (1 arcsec),
    # a little more for the terms each fold loses
    assert v.in_force_rms > 15.0 and 0.8 < v.candidate_loo_rms < 1.6 and v.better
    pure = (rng.normal(0, noise, 16) / cos_el, rng.normal(0, noise, 16))
    nine = ("P1", "P2", "P3", "P4", "P5", "P7", "P8", "P9")
    v = judge(_session(pure, az, el), nine)
    assert v.candidate_loo_rms > v.in_force_rms and not v.better
    assert "candidate" in v.describe() and ">=" in v.describe()


def test_a_bad_catalogue_names_file_and_row(tmp_path: Path) -> None:
    path = tmp_path / "cat.csv"
    path.write_text("name,aliases,ra_hms,dec_dms\nA,,01:00:00,+10:00:00\nB,,25:00:00,+10:00:00\n")
    with pytest.raises(PointingError, match=r"cat.csv: row 3: "):
        read_catalogue(path)
    path.write_text("name,ra\nA,01:00:00\n")
    with pytest.raises(PointingError, match=r"cat.csv: row 2: no column 'ra_hms'"):
        read_catalogue(path)
    path.write_text("# nothing\n")
    with pytest.raises(PointingError, match="no source"):
        read_catalogue(path)
    path.write_text("name,aliases,ra_hms,dec_dms\nA,,01:30:00,-10:30:00\n")
    (s,) = read_catalogue(path)
    assert (s.ra_deg, s.dec_deg) == (22.5, -10.5) and s.track.startswith("radec 01:30:00")


class Interrupting:
    """A daemon's answers until the first sweep, which Ctrl-C interrupts."""

    def __init__(self) -> None:
        self.sent: list[dict[str, Any]] = []
        self.offsets = {"az": 0.001, "el": -0.002}

    def request(self, req: Any, timeout: float | None = None) -> dict[str, Any]:
        self.sent.append(dict(req))
        cmd = req["cmd"]
        if cmd == "sweep" and not req.get("clear"):
            raise KeyboardInterrupt
        if cmd == "offset":
            self.offsets[req["axis"]] = req["value"]
        if cmd == "status":
            axis = {"ideal_deg": 45.0, "target_deg": 45.0}
            return {
                "ok": True,
                "status": {
                    "mode": "track",
                    "fault": None,
                    "axes": {"az": axis, "el": axis},
                    "in_force": {"offsets_deg": dict(self.offsets)},
                },
            }
        if cmd == "power":
            return {"ok": True, "last": 0, "rows": [], "fields": []}
        return {"ok": True}


def test_ctrl_c_stops_the_antenna_and_puts_the_offsets_back(tmp_path: Path) -> None:
    client = Interrupting()
    src = CatalogueSource("A", 10.0, 20.0, "radec 00:40:00 +20:00:00")
    choice = Choice([Pick(src, 45.0, 45.0, (0.0, 0.0))], {})
    with pytest.raises(SessionInterrupted, match="0 of 1 sources measured") as err:
        observe(client, choice, tmp_path / "s.csv", RunOptions(), lambda s: None, lambda s: None)
    assert err.value.measured == 0
    cmds = [r["cmd"] for r in client.sent]
    assert cmds[0] == "status" and "track" in cmds
    after = cmds[cmds.index("track") :]
    assert "stop" in after and after.index("stop") > after.index("sweep")
    assert client.offsets == {"az": 0.001, "el": -0.002}  # as they were
    assert not (tmp_path / "s.csv").exists()
