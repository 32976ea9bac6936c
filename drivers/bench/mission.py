"""The whole job on the simulated antenna as built (``--antenna FILE``,
default the realistic one shipped in ``hil/antennas/``), in four steps:

1. point at a few of the step-4 targets with no correction and measure the
   true pointing error: the sky distance between where the antenna's beam
   lies (its geometry and the true atmosphere of the moment) and the source;
2. calibrate both encoders through the daemon: a constant-velocity scan of
   each axis, ``classic`` and ``full`` tables fitted side by side and each
   measured against the simulator's true encoder error; the ``full`` tables
   loaded;
3. a pointing session: the refraction the daemon applies comes from a
   simulated weather station beside the antenna (sensor errors, on a true
   weather that drifts through the session: :mod:`.weatherfeed`), sent as
   ``ctl meteo --weather`` sends it every minute; by the antenna file's
   [session] method: ``cross`` (the default), ``pointing session``'s own
   code (:mod:`.crosssession`): up to [session] sources of the simulator's
   sky chosen over the visible sky, each tracked by the daemon and
   cross-scanned through the simulated receiver (one pass per axis); or
   ``centring`` (the 40 m's optical checks): the sources are centred by an
   observer with its centring noise (its own noise draw for each antenna
   and seed); then the terms chosen
   (:func:`~baldwin.drivers.pointing.select.select_terms`), the model
   fitted and loaded;
4. point at 30 targets over the whole sky (az 0..360, el 15..85, one sweep
   of azimuth with the elevation climbing and falling three times) and
   measure the error, every correction in force and the weather still
   drifting.

The report compares each fitted term with what the antenna file implies to
first order (:mod:`.expected`) and flags it beyond 3 sigma (:mod:`.compare`),
gives the floor the centring noise allows (sigma sqrt(terms/sources): the
RMS sky error of a least-squares model predicted at its own sources), what
the refraction formula leaves against ERFA and against the truth per
elevation, the station's errors and every weather update. The mission runs
the EIUs at 250 Hz (the ICD allows 100..4000; the default 1 kHz costs 2.2
times the CPU and changes nothing the pointing sees: the encoder tables'
residual is 0.003 counts instead of 0.0015). Everything runs on the
simulator's clock through the daemon's own loop and the ICD's frames;
deterministic for a seed: the calibration's ``ctl calibrate`` runs on a
thread in lock step with this one (:mod:`.lockstep`).
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import threading
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from baldwin.hil.antenna import Antenna
from baldwin.hil.antenna_file import default_antenna
from baldwin.hil.refraction import lift_arcsec
from baldwin.hil.simulator import SimConfig

from ..calibration import fit_table
from ..daemon.config import DaemonConfig, RatesSection
from ..errors import TableError
from ..pointing.fit import describe
from ..pointing.plan import EXTREMES, serpentine, session_sources
from ..pointing.refraction import Refraction
from ..pointing.select import select_terms
from ..pointing.session import Session
from ..pointing.weather import fit_refraction, radio_refraction
from ..sky import Site
from ..table import load_table
from .compare import compare, verdict
from .crosssession import run_cross_session
from .expected import first_order_terms
from .harness import Harness
from .lockstep import LockStep
from .weatherfeed import WeatherFeed

Progress = Callable[[str], None]
MISSION_SAMPLE_RATE_HZ = 250.0
"""The EIUs' rate in the mission (module docstring)."""
REFRACTION_ELEVATIONS = (10.0, 15.0, 20.0, 30.0, 45.0, 60.0, 80.0)
AFTER_TARGETS = 30
ARCSEC_PER_COUNT = 360.0 * 3600.0 / 2**20
"""One encoder count (ICD: 2^20 counts a turn)."""
BEFORE_TARGETS = 6
WEATHER_EVERY_S = 60.0
"""How often the station's reading goes to the daemon (simulated s)."""
AFTER_EL = (15.0, 85.0)
SESSION_BANDS = EXTREMES
"""The session's elevation bands (:data:`~baldwin.drivers.pointing.plan.EXTREMES`):
they span what step 4 measures, so the fit does not extrapolate."""
WHOLE_AZ = (0.0, 360.0)
CROSS_PASSES = 1
"""Passes per axis and source in the bench's cross session: one each way keeps
the mission within its 3 minutes; the uncertainty is then the pass's formal
error and the seeing (:mod:`~baldwin.drivers.pointing.crossscan`)."""


def samples_per_read(sample_rate_hz: float, setpoint_hz: float = 100.0) -> int:
    """Sample periods per read of the simulated bus: one setpoint period, as a
    reader woken at the setpoint rate takes them (each with its own stamp)."""
    return max(1, round(sample_rate_hz / setpoint_hz))


def antenna_key(antenna: Antenna) -> int:
    """A number of the antenna's physical properties (not its file name, nor how
    a session observes it: its [session] method, or which of its keys the file
    left to their defaults): the noise drawn for a seed differs from antenna to
    antenna, and only from antenna to antenna."""
    physical = dataclasses.replace(
        antenna,
        source="",
        session=dataclasses.replace(antenna.session, method="", defaults=()),
    )
    return zlib.crc32(repr(physical).encode())


@dataclass
class BenchResult:
    seed: int
    before: list[dict[str, float]] = field(default_factory=list)
    after: list[dict[str, float]] = field(default_factory=list)
    encoder: dict[str, dict[str, Any]] = field(default_factory=dict)
    model: dict[str, Any] = field(default_factory=dict)
    refraction: dict[str, Any] = field(default_factory=dict)
    weather: dict[str, Any] = field(default_factory=dict)
    session: dict[str, Any] = field(default_factory=dict)
    antenna: str = ""
    goal_arcsec: float = 2.5
    sample_rate_hz: float = MISSION_SAMPLE_RATE_HZ
    sim_seconds: float = 0.0
    wall_seconds: float = 0.0
    cpu_seconds: float = 0.0
    faults: list[str] = field(default_factory=list)

    @staticmethod
    def _rms(rows: list[dict[str, float]]) -> float:
        return float(np.sqrt(np.mean([r["error_arcsec"] ** 2 for r in rows]))) if rows else 0.0

    @property
    def goal_met(self) -> bool:
        return self._rms(self.after) <= self.goal_arcsec

    def verdict(self) -> str:
        rms = self._rms(self.after)
        n = len(self.after)
        if self.goal_met:
            return f"goal met: {rms:.2f} <= {self.goal_arcsec:g} arcsec RMS on {n} targets"
        return f"goal missed: {rms:.2f} > {self.goal_arcsec:g} arcsec RMS on {n} targets"

    def terms_verdict(self) -> str:
        c = self.model.get("comparison")
        return verdict(c) if c else "no model fitted"

    def report(self) -> dict[str, Any]:
        return {
            "seed": self.seed,
            "antenna": self.antenna,
            "pointing_rms_arcsec_before": self._rms(self.before),
            "pointing_max_arcsec_before": max(
                (r["error_arcsec"] for r in self.before), default=0.0
            ),
            "pointing_rms_arcsec_after": self._rms(self.after),
            "pointing_max_arcsec_after": max((r["error_arcsec"] for r in self.after), default=0.0),
            "targets_after": len(self.after),
            "goal_arcsec": self.goal_arcsec,
            "goal_met": self.goal_met,
            "verdict": self.verdict(),
            "terms_verdict": self.terms_verdict(),
            "encoder_residual_counts_rms": self.encoder,
            "model": self.model,
            "refraction": self.refraction,
            "weather": self.weather,
            "session": self.session,
            "sources_before": self.before,
            "sources_after": self.after,
            "sample_rate_hz": self.sample_rate_hz,
            "sim_seconds": self.sim_seconds,
            "wall_seconds": self.wall_seconds,
            "cpu_seconds": self.cpu_seconds,
            "faults": self.faults,
        }


def settle(h: Any, timeout: float = 600.0, poll: Callable[[], None] | None = None) -> None:
    """Run until the profile reached its goal and both axes stand still;
    ``poll`` is called every 0.25 s of it (the weather station's updates)."""
    end = h.sim.t + timeout
    while h.sim.t < end:
        h.run(0.25)
        if poll is not None:
            poll()
        axes = h.loop.axes.values()
        still = all(abs(h.sim.velocity(a)) < 2e-4 for a in ("az", "el"))  # servo noise ~2e-5
        if all(a.command_velocity == 0.0 for a in axes) and still:
            h.run(0.3)
            return
    raise RuntimeError(f"the antenna did not settle in {timeout} s (fault: {h.loop.fault})")


def point(
    h: Any,
    az: float,
    el: float,
    antenna: Antenna | Callable[[], Antenna] | None = None,
    poll: Callable[[], None] | None = None,
) -> dict[str, float]:
    """Go to (az, el), settle, and measure the true sky error (arcsec) of
    ``antenna`` (or of what it returns at that moment; default: the one the
    simulator flies by default)."""
    r = h.command(cmd="goto", az=az, el=el)
    if not r["ok"]:
        raise RuntimeError(f"goto {az} {el}: {r['error']}")
    settle(h, poll=poll)
    ant = antenna() if callable(antenna) else (antenna or _default())
    error = ant.error_arcsec(h.sim.position("az"), h.sim.position("el"), az, el)
    return {"az": az, "el": el, "error_arcsec": error, "t_s": float(h.sim.t)}


_DEFAULT: list[Antenna] = []


def _default() -> Antenna:
    if not _DEFAULT:
        _DEFAULT.append(default_antenna())
    return _DEFAULT[0]


def true_residual(model: Any, table: Any) -> float:
    p = 333_000.0 + np.arange(0, 128, 0.05)
    d = table.correct_array(p + model.reading_error(p)) - p
    return float(np.std(d))


def calibrate(
    h: Any, antenna: Antenna, axis: str, workdir: Path, progress: Progress
) -> dict[str, Any]:
    loop = h.loop
    node = loop.axes[axis].eiu
    here = min(max(h.loop.axes["az"].angle or 150.0, 30.0), 300.0)  # scan where we are
    start = {"az": (here, 40.0), "el": (here, 25.0)}[axis]
    point(h, *start, antenna=antenna)
    # through the daemon: it scans, keeps the samples, fits in another process, loads
    # (the candidate lands in the daemon's calibration.folder, where it may write)
    answer: dict[str, Any] = {}
    worker = threading.Thread(
        target=lambda: answer.update(
            h.command(cmd="calibrate", axis=axis, seconds=20.0, load=True)
        ),
        name=f"calibrate {axis}",
    )
    # the scan's waits in lock step with the simulator (a seed gives one result)
    gate = LockStep()
    calibrator = h.daemon.calibrator
    calibrator.pause = gate.pause
    try:
        worker.start()
        gate.drive(worker, lambda: h.run(0.1))
        worker.join()
    finally:
        calibrator.pause = time.sleep
    if not answer.get("ok") or not answer.get("loaded"):
        raise RuntimeError(f"calibrate {axis}: {answer.get('error') or answer.get('why')}")
    path = Path(answer["table"])
    shutil.copy2(path, workdir / f"{axis}.json")  # kept with the bench's other outputs
    truth = h.sim.eius[axis].model
    table = load_table(path)
    out: dict[str, Any] = {"full": true_residual(truth, table)}
    # what no table removes: the mean of the encoder's error is part of its zero
    # point (SPEC 1), so the model's P1 or P7 takes it (counts)
    p = 333_000.0 + np.arange(0, 128, 0.05)
    out["zero_point"] = float(np.mean(table.correct_array(p + truth.reading_error(p)) - p))
    # the 1981 procedure beside it, on the same samples (the daemon kept them)
    # (its table can ring where its stages are blind, and then rises more steeply
    # than any table the daemon loads: that is said, with the loader's words)
    try:
        classic = fit_table([answer["samples"]], node, "classic", axis, sample_rate_hz=None)
        out["classic"] = true_residual(truth, classic.table)
        classic_said = f"{out['classic']:.4f}"
    except TableError as err:
        out["classic"] = None
        out["classic_refused"] = str(err)
        classic_said = "refused by the table loader"
    settle(h)
    p = 333_000.0 + np.arange(0, 128, 0.05)
    out["uncorrected"] = float(np.std(truth.reading_error(p)))
    progress(
        f"  {axis}: uncorrected {out['uncorrected']:.3f}, classic {classic_said}, "
        f"full {out['full']:.4f} counts RMS against the simulator's truth"
    )
    return out


def refraction_report(feed: WeatherFeed, first: dict[str, float]) -> dict[str, Any]:
    """What the refraction loaded at the start leaves, per elevation (arcsec):
    the formula against ERFA for the station's reading (the fit's own
    residual), ERFA against the truth for the true weather (the two
    physics), and the formula against the truth (what the pointing sees)."""
    reading = (first["pressure_hpa"], first["temperature_c"], first["relative_humidity"])
    truth = feed.station.truth(first["t_s"])
    acu = Refraction(first["r0"], first["b1"], first["b2"])
    els = np.asarray(REFRACTION_ELEVATIONS)
    erfa_reading = radio_refraction(*reading, els)
    erfa_truth = radio_refraction(
        truth.pressure_hpa, truth.temperature_c, truth.relative_humidity, els
    )
    rows = []
    for i, el in enumerate(REFRACTION_ELEVATIONS):
        true = lift_arcsec(truth, el)
        formula = acu.correction(el)[0]
        rows.append(
            {
                "el": el,
                "truth_arcsec": true,
                "acu_arcsec": formula,
                "formula_minus_erfa_arcsec": formula - float(erfa_reading[i]),
                "erfa_minus_truth_arcsec": float(erfa_truth[i]) - true,
                "residual_arcsec": formula - true,
            }
        )
    return {
        "enabled": True,
        "r0": first["r0"],
        "b1": first["b1"],
        "b2": first["b2"],
        "station_reading": dict(
            zip(("pressure_hpa", "temperature_c", "relative_humidity"), reading, strict=True)
        ),
        "true_weather": {
            "pressure_hpa": truth.pressure_hpa,
            "temperature_c": truth.temperature_c,
            "relative_humidity": truth.relative_humidity,
        },
        "by_elevation": rows,
    }


def _refraction_left(
    feed: WeatherFeed, t: float
) -> Callable[[np.ndarray[Any, Any]], np.ndarray[Any, Any]] | None:
    """The true refraction less the formula in force, at simulated time ``t``
    (the middle of the session), as a function of elevation (arcsec)."""
    if not feed.enabled or not feed.updates:
        return None
    last = [u for u in feed.updates if u["t_s"] <= t][-1]
    acu = Refraction(last["r0"], last["b1"], last["b2"])
    truth = feed.station.truth(t)

    def left(el: np.ndarray[Any, Any]) -> np.ndarray[Any, Any]:
        return np.array([lift_arcsec(truth, float(e)) - acu.correction(float(e))[0] for e in el])

    return left


def _tour(h: Any, targets: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The targets in the order that starts at the near end."""
    here = h.sim.position("az")
    return targets if abs(targets[0][0] - here) <= abs(targets[-1][0] - here) else targets[::-1]


def run_mission(
    seed: int = 1,
    workdir: Path | None = None,
    progress: Progress = print,
    n_before: int = BEFORE_TARGETS,
    n_session: int | None = None,
    noise_arcsec: float | None = None,
    harness: Any = None,
    antenna: Antenna | None = None,
    goal_arcsec: float = 2.5,
    n_after: int = AFTER_TARGETS,
    after_az: tuple[float, float] = WHOLE_AZ,
    session_az: tuple[float, float] = WHOLE_AZ,
    sample_rate_hz: float = MISSION_SAMPLE_RATE_HZ,
    weather_every_s: float = WEATHER_EVERY_S,
    method: str | None = None,
    passes: int = CROSS_PASSES,
) -> BenchResult:
    """The mission; ``n_session`` and ``noise_arcsec`` default to the antenna
    file's [session] (and say so when the file has none). ``harness``:
    anything with ``run``, ``command``, ``sim.position/velocity/t/eius``,
    ``loop.axes`` and the capture of calibration scans (the in-process
    :class:`Harness` by default, at ``sample_rate_hz``). ``method``: the
    session's, default the file's [session] method; ``passes``: per axis
    and source in a cross session."""
    wall = time.perf_counter()
    cpu = time.process_time()
    antenna = antenna or default_antenna()
    session_of_file = antenna.session
    n_session = n_session or session_of_file.sources
    method = method or session_of_file.method
    noise = session_of_file.centring_noise_arcsec if noise_arcsec is None else noise_arcsec
    observer = antenna
    if noise != session_of_file.centring_noise_arcsec:
        observer = dataclasses.replace(
            antenna, session=dataclasses.replace(session_of_file, centring_noise_arcsec=noise)
        )
    workdir = workdir or Path(".")
    workdir.mkdir(parents=True, exist_ok=True)
    if harness is None:
        config = DaemonConfig()
        config = dataclasses.replace(
            config, rates=dataclasses.replace(config.rates, sample_hz=sample_rate_hz)
        )
        h = Harness.make(
            SimConfig(
                seed=seed,
                az_start_deg=30.0,
                el_start_deg=30.0,
                antenna=antenna,
                sample_rate_hz=sample_rate_hz,
            ),
            config=config,
            samples_per_read=samples_per_read(sample_rate_hz, config.rates.setpoint_hz),
            sky_clock=True,
            folder=workdir,  # the daemon's state with the bench's outputs: a signal
        )  # that ends the bench before its finally finds no folder of the harness's own
    else:
        h = harness
        sample_rate_hz = float(
            getattr(getattr(h.loop, "config", None), "rates", RatesSection()).sample_hz
        )
    try:
        h.keep_sent = False
        h.run(0.5)
        result = BenchResult(
            seed, antenna=antenna.source, goal_arcsec=goal_arcsec, sample_rate_hz=sample_rate_hz
        )
        result.session = {
            "sources": n_session,
            "centring_noise_arcsec": noise,
            "method": method,
            "defaults": list(session_of_file.defaults),
            "from_file": session_of_file.describe(),
        }
        progress(f"antenna {antenna.source}; session: {session_of_file.describe()}")
        # the observer's noise: its own draw for each antenna and seed
        rng = np.random.default_rng([seed, antenna_key(antenna)])
        feed = WeatherFeed(h, antenna, seed, weather_every_s)
        after_targets = serpentine(seed + 11, n_after, AFTER_EL, after_az)
        before_targets = after_targets[:: max(1, n_after // n_before)][:n_before]
        progress(f"1/4 pointing at {len(before_targets)} of the targets with no correction")
        if feed.enabled:
            h.command(cmd="meteo", mode="default")
        for az, el in _tour(h, before_targets):
            result.before.append(point(h, az, el, feed.now))
        progress(
            f"  sky error {result._rms(result.before):.1f} arcsec RMS, max "
            f"{max(r['error_arcsec'] for r in result.before):.1f}"
        )
        progress("2/4 calibrating both encoders (velocity scans, classic and full fitted)")
        for axis in ("az", "el"):
            result.encoder[axis] = calibrate(h, antenna, axis, workdir, progress)
        if method == "cross":
            said = f"by cross-scans ({passes} pass per axis) through the receiver"
        else:
            said = f"centred by hand, centring noise {noise:g} arcsec"
        progress(
            f"3/4 pointing session on {n_session} sources {said}, the refraction from the "
            f"weather station every {weather_every_s:g} s"
        )
        if feed.enabled:
            first = feed.send()
            result.refraction = refraction_report(feed, first)
            fit_lines = fit_refraction(
                first["pressure_hpa"], first["temperature_c"], first["relative_humidity"]
            ).lines()
            for line in fit_lines:
                progress(f"  {line}")
            progress(
                "  formula minus the truth: "
                + ", ".join(
                    f"{x['residual_arcsec']:+.2f} at {x['el']:g}"
                    for x in result.refraction["by_elevation"]
                )
            )
        else:
            h.command(cmd="meteo", mode="default")
            result.refraction = {"enabled": False}
        session_start = float(h.sim.t)
        if method == "cross":
            setup = antenna.receiver
            beam = setup.receiver.fwhm_arcsec(setup.dish)
            site = Site(setup.site.latitude_deg, setup.site.longitude_deg, setup.site.height_m)
            cross = run_cross_session(
                h, n_session, site, beam, workdir, lambda line: progress(f"  {line}"), feed.poll,
                passes=passes,
            )  # fmt: skip
            session = cross.session
            result.session.update(cross.report(beam))
            floor_sigma = float(result.session["offset_sigma_arcsec_median"])
        else:
            rows = []
            plan = session_sources(seed + 7, n_session, az_range=session_az, bands=SESSION_BANDS)
            for az, el in _tour(h, plan):
                point(h, az, el, feed.now, feed.poll)
                off_az, off_el = dataclasses.replace(
                    observer, atmosphere=feed.now().atmosphere
                ).centre(az, el, h.sim.position("az"), h.sim.position("el"), rng)
                rows.append((az, el, off_az, off_el))
            a = np.array(rows)
            session = Session(
                a[:, 0], a[:, 1], a[:, 2], a[:, 3], np.ones(len(rows)), "bench session"
            )
            floor_sigma = noise
        session_t = 0.5 * (session_start + float(h.sim.t))
        fit = select_terms(session)
        r = h.command(cmd="pointing_model", mode="new", params=fit.model.nonzero())
        if not r["ok"]:
            raise RuntimeError(f"pointing_model: {r['error']}")
        expected = first_order_terms(antenna)
        # the encoders' zero points beyond the file's (the mean of their errors)
        expected["P1"] += result.encoder["az"]["zero_point"] * ARCSEC_PER_COUNT
        expected["P7"] += result.encoder["el"]["zero_point"] * ARCSEC_PER_COUNT
        comparison = compare(fit, expected, _refraction_left(feed, session_t))
        floor = floor_sigma * math.sqrt(len(fit.terms) / fit.used)
        result.model = {
            "parameters_arcsec": fit.model.as_dict(),
            "sigma_arcsec": fit.sigma,
            "sigma_with_left_out_arcsec": fit.sigma_model,
            "terms": list(fit.terms),
            "rms_before_arcsec": fit.rms_before,
            "rms_after_arcsec": fit.rms_after,
            "expected_arcsec": expected,
            "comparison": comparison,
            "groups": [g.to_dict() for g in fit.groups],
            "noise_floor_arcsec": floor,
            "centring_noise_arcsec": noise,
            "noise_floor_sigma_arcsec": floor_sigma,
            "session_sources": n_session,
            "session_sources_used": fit.used,
            "decisions": list(fit.decisions),
            "outliers": list(fit.outliers),
            "warnings": list(fit.warnings),
            "selection": fit.selection,
        }
        progress(f"  model fitted: session RMS {fit.rms_before:.1f} -> {fit.rms_after:.2f} arcsec")
        for d in fit.decisions:
            progress(f"    {describe(d)}")
        for g in fit.groups:
            progress(f"    GROUP: {g.describe()}")
        progress(
            f"  noise floor: {floor_sigma:.2f} x sqrt({len(fit.terms)} terms / {fit.used} sources) "
            f"= {floor:.2f} arcsec RMS"
        )
        progress(f"  {verdict(comparison)}")
        progress(
            f"4/4 pointing at {n_after} targets over the whole sky (az {after_az[0]:g}.."
            f"{after_az[1]:g}, el {AFTER_EL[0]:g}..{AFTER_EL[1]:g}), every correction in force"
        )
        for az, el in _tour(h, after_targets):
            result.after.append(point(h, az, el, feed.now, feed.poll))
        result.after.sort(key=lambda row: after_targets.index((row["az"], row["el"])))
        progress(
            f"  sky error {result._rms(result.after):.2f} arcsec RMS, max "
            f"{max(r['error_arcsec'] for r in result.after):.2f}"
        )
        st = feed.station
        result.weather = {
            "station_bias": dict(
                zip(("pressure_hpa", "temperature_c", "relative_humidity"), st.bias, strict=True)
            ),
            "drift_per_hour": dict(
                zip(
                    ("pressure_hpa", "temperature_c", "relative_humidity"),
                    (d * 3600 for d in st.drift),
                    strict=True,
                )
            ),
            "updates": feed.updates,
            "refused_updates": feed.refused,
        }
        result.faults = [e["reason"] for e in h.loop.faults.history if e["event"] == "fault"]
        result.sim_seconds = h.sim.t
        result.wall_seconds = time.perf_counter() - wall
        result.cpu_seconds = time.process_time() - cpu
        return result
    finally:
        if harness is None:  # made here: its daemon, threads and folder go with it
            h.close()
