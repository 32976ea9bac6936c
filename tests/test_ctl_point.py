"""``ctl point`` end to end across processes: ``baldwin sim`` (its receiver
and sky), ``baldwin daemon`` and ``baldwin ctl point``, each its own process.

The truth is the simulator's, from outside the code under test: the antenna
file's structure errors (az_zero, el_zero, collimation) and the true
refraction, through the simulator's own geometry (``Antenna.encoder_for``),
give where the encoders must be for the beam to lie on the source; the
simulator's side channel gives how far the daemon's encoder reading is from
the true angle there (the EIUs' periodic error, no table loaded). ``ctl
point`` must find that offset within its stated uncertainty.
"""

from __future__ import annotations

import csv
import json
import math
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from baldwin.drivers.client import request
from baldwin.hil.antenna_file import load_antenna
from baldwin.hil.sky import Site, load_sources, topocentric

from .support.processes import Proc, link_section, pin_pty, wait_ready, write_config

ANTENNA = """
[axes]
az_zero = 40.0
el_zero = -25.0
collimation = 15.0
[atmosphere]
pressure_hpa = 912.0
temperature_c = 8.0
relative_humidity = 0.5
"""
LOADED_TIMEOUT_S = 1.0
"""The ACUs' watchdog and the daemon's silence margin (s): a minute of three
processes in real time on a machine shared with others (load 9 on 2 cores
when this was written) holds a process back past the ICD's 100 ms; the
bounds themselves are proved in process, on the simulator's clock."""
LOAD_FAULTS = ("stale encoder stream", "setpoint timeout", "heartbeat lost")
"""Faults a loaded machine latches in a cross-process run (reset and retried, said)."""
START = (100.0, 45.0)
"""Where the simulator's axes start (deg, encoder frame)."""


def epoch_near_start() -> tuple[float, str]:
    """A UTC (Unix s) at which a catalogue source is within a few degrees of
    the axes' start, rising, 30..60 deg up: the track begins without a long slew."""
    sources = load_sources()
    best: tuple[float, float, str] = (1e9, 0.0, "")
    for t in np.arange(1798761600.0, 1798761600.0 + 86400.0, 120.0):
        az, el = topocentric(sources, float(t), Site())
        d = np.hypot((az - START[0]) * np.cos(np.radians(el)), el - START[1])
        k = int(np.argmin(d))
        if d[k] < best[0]:
            best = (float(d[k]), float(t), sources[k].name)
    return best[1], best[2]


def truth(path: Path) -> dict[str, Any]:
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(5.0)
        s.connect(str(path))
        s.sendall(b'{"cmd": "truth"}\n')
        data = b""
        while not data.endswith(b"\n"):
            chunk = s.recv(4096)
            assert chunk, "the side channel closed"
            data += chunk
    return json.loads(data)  # type: ignore[no-any-return]


def sim_wall_offset(path: Path) -> float:
    """Unix wall time at the simulator's t = 0 (s), from the side channel's
    fastest of ten answers."""
    best = (1e9, 0.0)
    for _ in range(10):
        before = time.time()
        t = truth(path)["t"]
        after = time.time()
        best = min(best, (after - before, 0.5 * (before + after) - t))
    return best[1]


def run_point(tmp: Path, seed: int) -> dict[str, float]:
    antenna = tmp / "antenna.toml"
    antenna.write_text(ANTENNA)
    epoch, name = epoch_near_start()
    side = tmp / "truth.sock"
    sim = Proc(
        tmp, "sim", "sim", "--transport", "serial", "--duration", "900", "--seed", str(seed),
        "--antenna", str(antenna), "--epoch", str(epoch), "--truth", str(side),
        "--setpoint-timeout", str(LOADED_TIMEOUT_S),
    )  # fmt: skip
    procs = [sim]
    try:
        where = pin_pty(sim.line("simulator ready").split("serial port ")[1].split(" ")[0])
        cfg = write_config(tmp, link_section("serial", where), stale_margin=LOADED_TIMEOUT_S)
        daemon = Proc(tmp, "daemon", "daemon", "--config", str(cfg))
        procs.append(daemon)
        sock = tmp / "ctl.sock"
        wait_ready(sock)
        w0 = sim_wall_offset(side)
        src = [s for s in load_sources() if s.name == name]
        now = time.time()
        walls = np.arange(now - 5.0, now + 400.0, 1.0)
        points = []
        for w in walls:
            az, el = topocentric(src, epoch + (w - w0), Site())
            points.append([float(w), float(az[0]), float(el[0])])
        for attempt in range(3):
            # a fault of the machine's load (the pty overrun while the daemon was held
            # back, an ACU watchdog) is not what this test measures: reset, say so, again
            fault = request(str(sock), {"cmd": "status"})["status"]["fault"]
            if fault is not None:
                print(f"attempt {attempt}: a fault of the load, reset: {fault['reason']}")
                assert any(w in fault["reason"] for w in LOAD_FAULTS), fault
                assert request(str(sock), {"cmd": "reset"})["ok"]
                time.sleep(1.0)
            answer = request(str(sock), {"cmd": "track", "mode": "new", "points": points})
            assert answer["ok"], answer
            time.sleep(15.0)  # the slew and the settling
            out = subprocess.run(
                [
                    sys.executable, "-m", "baldwin", "ctl", "--socket", str(sock), "--json",
                    "point", "--passes", "3", "--session", str(tmp / "session.csv"),
                ],
                capture_output=True, text=True, timeout=300,
            )  # fmt: skip
            if out.returncode == 0 or not any(
                w in out.stderr for w in ("the mode is stop", "a fault is latched")
            ):
                break
        assert out.returncode == 0, out.stderr
        result = json.loads(out.stdout)
        # where the beam is on the source: the daemon's offsets then, from the truth
        off_az, off_el = result["offset_az_arcsec"], result["offset_el_arcsec"]
        for axis, value in (("az", off_az), ("el", off_el)):
            req = {"cmd": "offset", "axis": axis, "mode": "absolute", "value": value / 3600}
            answer = request(str(sock), req)
            assert answer["ok"], answer
        time.sleep(3.0)
        model = load_antenna(antenna)
        deltas, needed = [], []
        for _ in range(10):
            # the truth before and after the status, averaged: the track moves the axes
            # ~15 arcsec/s, so one answer's latency would be a bias
            before = truth(side)
            status = request(str(sock), {"cmd": "status"})["status"]
            after = truth(side)
            t = {k: 0.5 * (before[k] + after[k]) for k in ("t", "az", "el")}
            deltas.append(
                (
                    status["axes"]["az"]["encoder_deg"] - t["az"],
                    status["axes"]["el"]["encoder_deg"] - t["el"],
                )
            )
            sky_az, sky_el = topocentric(src, epoch + t["t"], Site())
            enc = model.encoder_for(float(sky_az[0]), float(sky_el[0]))
            needed.append((enc[0] - float(sky_az[0]), enc[1] - float(sky_el[0])))
            time.sleep(0.1)
        d_az, d_el = np.median(np.array(deltas), axis=0) * 3600.0
        n_az, n_el = np.median(np.array(needed), axis=0) * 3600.0
        el = result["el_deg"]
        cos_el = math.cos(math.radians(el))
        with (tmp / "session.csv").open() as f:
            rows = list(csv.DictReader(f))
        assert len(rows) == 1 and float(rows[0]["offset_az"]) == pytest.approx(off_az, abs=1e-3)
        return {
            "source": name,
            "el": el,
            "expected_az_sky": (n_az + d_az) * cos_el,
            "expected_el": n_el + d_el,
            "measured_az_sky": result["offset_az_sky_arcsec"],
            "measured_el": off_el,
            "sigma_az_sky": result["sigma_az_sky_arcsec"],
            "sigma_el": result["sigma_el_arcsec"],
            "width_az": result["width_arcsec"]["az"],
            "width_el": result["width_arcsec"]["el"],
        }
    finally:
        for p in reversed(procs):
            p.stop()


@pytest.mark.timeout(900)  # three processes, six 12 s passes, and retries under load
@pytest.mark.parametrize("seed", [1, 2])
def test_ctl_point_measures_the_injected_offset_within_its_uncertainty(
    tmp_path: Path, seed: int
) -> None:
    r = run_point(tmp_path, seed)
    print(json.dumps(r))
    # the beam: 1.2 lambda/D at 22 GHz on 40 m = 84.3 arcsec, as the daemon's encoder
    # readings see it: no correction table is loaded, and the EIUs' periodic error
    # (0.5 count over a 128-count period) stretches or shrinks the scale of a pass
    # by up to 2.5 % where the source lies
    assert r["width_az"] == pytest.approx(84.3, rel=0.08)
    assert r["width_el"] == pytest.approx(84.3, rel=0.08)
    for axis in ("az_sky", "el"):
        err = r[f"measured_{axis}"] - r[f"expected_{axis}"]
        sigma = r[f"sigma_{axis}"]
        assert 0.0 < sigma < 3.0, (axis, r)
        assert abs(err) < 3.0 * sigma + 0.3, (axis, err, sigma, r)
