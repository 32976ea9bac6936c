"""The bench's pointing session the radio way: ``pointing session``'s own code
(:mod:`baldwin.drivers.sky.session_run`: the Halton choice of catalogue
sources, a ``track`` and the cross-scans of ``ctl point`` for each) run on the
in-process daemon and the simulator's receiver, on the simulator's clock.

The harness must have been made with ``sky_clock=True`` (the daemon's wall
clock is then the simulator's sky's: its celestial tracks meet the
simulator's sources). The sky is the simulator's catalogue
(``hil/data/sources.toml``), named to the daemon by ``radec``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baldwin.hil.sky import load_sources

from ..pointing.point import PointOptions
from ..pointing.session import Session
from ..sky import Site
from ..sky.angles import format_dec, format_ra
from ..sky.session_run import (
    CatalogueSource,
    Choice,
    Limits,
    Measured,
    RunOptions,
    choose,
    observe,
)


class HarnessClient:
    """A harness seen as :class:`~baldwin.drivers.pointing.point.Requester`,
    with ``sleep`` (simulated s, ``poll`` called every 0.25 s of it: the
    weather station) and ``clock`` (the daemon's wall clock, Unix s)."""

    def __init__(self, h: Any, poll: Callable[[], None] | None = None) -> None:
        self.h = h
        self.poll = poll

    def request(self, req: Mapping[str, Any], timeout: float | None = None) -> dict[str, Any]:
        answer: dict[str, Any] = self.h.command(**dict(req))
        return answer

    def sleep(self, seconds: float) -> None:
        left = seconds
        while left > 1e-9:
            step = min(0.25, left)
            self.h.run(step)
            left -= step
            if self.poll is not None:
                self.poll()

    def clock(self) -> float:
        link = getattr(self.h, "link", None)  # the live bench's daemon runs on real time
        return float(link.clock.wall()) if link is not None else time.time()


def simulator_catalogue() -> list[CatalogueSource]:
    """The simulator's sky as a catalogue to choose from, tracked by ``radec``."""
    out = []
    for s in load_sources():
        ra, dec = math.degrees(s.ra_rad), math.degrees(s.dec_rad)
        out.append(CatalogueSource(s.name, ra, dec, f"radec {format_ra(ra)} {format_dec(dec)}"))
    return out


@dataclass
class CrossSession:
    """What the session measured: the sources (chosen and not), the rows, the session."""

    choice: Choice
    measured: list[Measured]
    session: Session

    def report(self, beam_expected: float) -> dict[str, Any]:
        done = [m.result for m in self.measured if m.result is not None]
        widths = [w for r in done for w in (r.sky["az"].width, r.sky["el"].width)]
        sigmas = [s for r in done for s in (r.sky["az"].sigma, r.sky["el"].sigma)]
        return {
            "beam_fwhm_arcsec_median": float(np.median(widths)) if widths else None,
            "beam_fwhm_arcsec_expected": beam_expected,
            "offset_sigma_arcsec_median": float(np.median(sigmas)) if sigmas else None,
            "offset_sigma_arcsec_worst": float(np.max(sigmas)) if sigmas else None,
            "sources_used": [m.pick.source.name for m in self.measured if m.result is not None],
            "sources_not_used": {
                m.pick.source.name: m.why for m in self.measured if m.result is None
            },
            "sources_ineligible": self.choice.ineligible,
        }


def run_cross_session(
    h: Any,
    n: int,
    site: Site,
    beam_arcsec: float,
    workdir: Path,
    say: Callable[[str], None],
    poll: Callable[[], None] | None = None,
    limits: Limits | None = None,
    passes: int = 2,
) -> CrossSession:
    """Choose ``n`` sources of the simulator's sky visible now (the daemon's
    clock), cross-scan each through the daemon, and return the session
    (``workdir/session.csv`` holds its rows)."""
    client = HarnessClient(h, poll)
    options = RunOptions(PointOptions(beam=beam_arcsec, passes=passes))
    limits = limits or Limits(min_el=15.0, max_el=85.0, window_s=2400.0)
    axes = h.loop.axes
    start = (axes["az"].angle, axes["el"].angle)
    here = None if None in start else (float(start[0]), float(start[1]))
    choice = choose(simulator_catalogue(), n, client.clock(), site, limits, here)
    csv_path = workdir / "session.csv"
    csv_path.unlink(missing_ok=True)
    measured = observe(client, choice, csv_path, options, say, client.sleep, client.clock)
    done = [m.result for m in measured if m.result is not None]
    if len(done) < 3:
        raise RuntimeError(
            f"the cross session measured {len(done)} of {len(measured)} sources: "
            + "; ".join(f"{m.pick.source.name}: {m.why}" for m in measured if m.result is None)
        )
    az = np.array([r.az for r in done])
    el = np.array([r.el for r in done])
    oaz = np.array([r.offset_az for r in done])
    oel = np.array([r.sky["el"].offset for r in done])
    sig = np.array([math.hypot(r.sigma_az, r.sky["el"].sigma) for r in done])
    session = Session(az, el, oaz, oel, 1.0 / np.maximum(sig, 0.01) ** 2, str(csv_path))
    return CrossSession(choice, measured, session)
