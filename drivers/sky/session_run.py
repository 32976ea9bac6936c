"""``pointing session``: choose sources over the visible sky, cross-scan each
through the daemon, fit the model, and load it only if it does better.

The choice (:func:`choose`): target cells from a Halton sequence (bases 2
and 3) in azimuth 0..360 deg and sin(elevation) over ``min_el``..``max_el``
(equal areas of the sky), and for each cell the nearest catalogue source not
yet taken that is eligible: above ``min_el`` and below ``max_el`` (deg)
throughout ``window_s`` (s) from now (it neither sets nor climbs into the
zenith keyhole while the session lasts) and at least ``sun_deg`` (deg) from
the Sun. The sources are then visited in a greedy nearest-neighbour tour from
where the antenna is.

Each source is two requests to the daemon: ``track`` (its catalogue name or
``radec``), and, once the beam is on it, the cross-scan of ``ctl point``
(:func:`~.point.point`); the result is appended to the session CSV at once,
so an interrupted session keeps every source it finished.

The load rule is the one ``ctl calibrate --load`` applies to tables: the
candidate goes in only if it does better than what is in force on the same
held-out data. For a model the held-out data are the session's sources
themselves, each left out in turn: the candidate's error at a source is its
prediction from a fit of the same terms to the others (leave-one-out); the
model in force's error there is what was measured (the offsets are the
corrections it missed). Loaded when the leave-one-out RMS on the sky is
below the measured RMS on the sky (arcsec).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..client import ClientError
from ..errors import PointingError
from ..files import read_text
from ..pointing.crossscan import PassFit, fit_pass
from ..pointing.fit import DEFAULT_TERMS, ModelFit, fit_model
from ..pointing.model import PointingModel
from ..pointing.point import (
    PointOptions,
    PointResult,
    Requester,
    _pass_points,
    append_session,
    point,
)
from ..pointing.select import select_terms
from ..pointing.session import Session, load_session
from ..pointing.terms import FITTABLE, design
from . import Site, Target, parse_target, where
from . import catalogue as default_catalogue
from .angles import format_dec, format_ra, parse_dec, parse_ra

Say = Callable[[str], None]


@dataclass(frozen=True)
class CatalogueSource:
    """A source to choose from: ``name``, ICRS position (deg), and the target
    string the daemon's ``track`` takes for it."""

    name: str
    ra_deg: float
    dec_deg: float
    track: str


def project_catalogue() -> list[CatalogueSource]:
    """The project's pointing sources (``drivers/sky/sources.csv``), tracked by name."""
    return [
        CatalogueSource(s.name, s.ra_deg, s.dec_deg, s.name) for s in default_catalogue.sources()
    ]


def read_catalogue(path: Path) -> list[CatalogueSource]:
    """A catalogue CSV of the project's form (``name,aliases,ra_hms,dec_dms``,
    ``#`` comments), tracked by ``radec`` (the daemon need not know the names)."""
    text = read_text(path, PointingError, "source catalogue")
    rows = [line for line in text.splitlines() if line.strip() and not line.startswith("#")]
    out = []
    for n, row in enumerate(csv.DictReader(rows), start=2):
        try:
            ra, dec = parse_ra(row["ra_hms"]), parse_dec(row["dec_dms"])
            name = row["name"].strip()
        except KeyError as err:
            raise PointingError(
                f"{path}: row {n}: no column {err}; expected name,aliases,ra_hms,dec_dms"
            ) from None
        except (PointingError, AttributeError) as err:
            raise PointingError(f"{path}: row {n}: {err}") from None
        out.append(CatalogueSource(name, ra, dec, f"radec {format_ra(ra)} {format_dec(dec)}"))
    if not out:
        raise PointingError(f"{path}: no source (expected a header name,aliases,ra_hms,dec_dms)")
    return out


def halton(index: int, base: int) -> float:
    """The ``index``-th (1, 2, ...) term of van der Corput's sequence in ``base``: 0..1."""
    if index < 1 or base < 2:
        raise ValueError(f"halton: index >= 1 and base >= 2, got {index}, {base}")
    f, r, i = 1.0, 0.0, index
    while i > 0:
        f /= base
        r += f * (i % base)
        i //= base
    return r


def separation_deg(az1: Any, el1: Any, az2: Any, el2: Any) -> Any:
    """Angle (deg) between two directions given as az/el (deg); arrays broadcast."""
    a1, e1, a2, e2 = (np.radians(np.asarray(v, dtype=float)) for v in (az1, el1, az2, el2))
    c = np.sin(e1) * np.sin(e2) + np.cos(e1) * np.cos(e2) * np.cos(a1 - a2)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


@dataclass(frozen=True)
class Limits:
    """What a source must satisfy: elevation ``min_el``..``max_el`` (deg) over
    ``window_s`` (s) from now, sampled every ``step_s`` (s), and ``sun_deg``
    (deg) from the Sun."""

    min_el: float = 15.0
    max_el: float = 85.0
    sun_deg: float = 10.0
    window_s: float = 1800.0
    step_s: float = 60.0


@dataclass(frozen=True)
class Pick:
    """A chosen source: its position now (deg) and the cell it was chosen for (deg)."""

    source: CatalogueSource
    az: float
    el: float
    cell: tuple[float, float]


@dataclass(frozen=True)
class Choice:
    """The sources chosen, in the order to visit, and those not eligible (name: why)."""

    picks: list[Pick]
    ineligible: dict[str, str]


def eligible(
    sources: Sequence[CatalogueSource], utc: float, site: Site, limits: Limits
) -> tuple[list[tuple[CatalogueSource, float, float]], dict[str, str]]:
    """(source, az, el now) of the eligible sources, and why each other one is not."""
    steps = max(1, math.ceil(limits.window_s / limits.step_s))
    times = utc + np.linspace(0.0, limits.window_s, steps + 1)
    sun = where(parse_target("sun"), times, site)
    ok: list[tuple[CatalogueSource, float, float]] = []
    why: dict[str, str] = {}
    for s in sources:
        p = where(Target("radec", s.name, s.ra_deg, s.dec_deg), times, site)
        low, high = float(np.min(p.el)), float(np.max(p.el))
        near = float(np.min(separation_deg(p.az, p.el, sun.az, sun.el)))
        if low < limits.min_el:
            why[s.name] = (
                f"el {low:.1f} deg within {limits.window_s:.0f} s, below {limits.min_el:g}"
            )
        elif high > limits.max_el:
            why[s.name] = (
                f"el {high:.1f} deg within {limits.window_s:.0f} s, above {limits.max_el:g}"
            )
        elif near < limits.sun_deg:
            why[s.name] = f"{near:.1f} deg from the Sun, nearer than {limits.sun_deg:g}"
        else:
            ok.append((s, float(p.az[0]), float(p.el[0])))
    return ok, why


def choose(
    sources: Sequence[CatalogueSource],
    n: int,
    utc: float,
    site: Site,
    limits: Limits = Limits(),
    start: tuple[float, float] | None = None,
) -> Choice:
    """Up to ``n`` eligible sources, one per Halton cell (module docstring),
    no repeats, in a nearest-neighbour tour from ``start`` (az, el deg)."""
    if n < 1:
        raise PointingError(f"session: --sources {n}: expected at least 1")
    pool, why = eligible(sources, utc, site, limits)
    lo, hi = (math.sin(math.radians(x)) for x in (limits.min_el, limits.max_el))
    picks: list[Pick] = []
    free = list(pool)
    i = 0
    while free and len(picks) < n:
        i += 1
        cell_az = 360.0 * halton(i, 2)
        cell_el = math.degrees(math.asin(lo + (hi - lo) * halton(i, 3)))
        d = separation_deg(cell_az, cell_el, [p[1] for p in free], [p[2] for p in free])
        k = int(np.argmin(d))
        s, az, el = free.pop(k)
        picks.append(Pick(s, az, el, (cell_az, cell_el)))
    tour: list[Pick] = []
    here = start
    while picks:
        if here is None:
            k = 0
        else:
            d = separation_deg(here[0], here[1], [p.az for p in picks], [p.el for p in picks])
            k = int(np.argmin(d))
        tour.append(picks.pop(k))
        here = (tour[-1].az, tour[-1].el)
    return Choice(tour, why)


@dataclass
class Measured:
    """What became of each source: ``result`` when measured, else ``why`` not."""

    pick: Pick
    result: PointResult | None = None
    why: str = ""
    note: str = ""
    """How it was found (a peak-up's outcome), when the first scans missed."""


@dataclass
class RunOptions:
    """``on_source_arcsec``: how near the target the beam must be, on the sky on
    both axes, before the scans; ``settle_s``: held there first; ``slew_timeout_s``."""

    point: PointOptions = field(default_factory=PointOptions)
    on_source_arcsec: float = 10.0
    settle_s: float = 2.0
    slew_timeout_s: float = 600.0
    search_width: float = 4.0
    """The peak-up's half pass (beam widths)."""
    search_rounds: int = 3
    """Peak-up rounds (an elevation pass, then an azimuth pass) at most."""
    max_az_step_arcsec: float = 450.0
    """The largest azimuth step on the axis a pass may start with (arcsec): a
    pass of ``width`` beams on the sky is ``width x beam / cos el`` on the
    azimuth axis, and the step to its start is a following error for the ACU
    (at el 77 deg a 2.5-beam pass is a 920 arcsec step, beyond what the
    daemon's following-error bound lets the ACU lag); above the elevation
    where it would exceed this, the passes (and the peak-up's) narrow."""

    def at(self, el_deg: float) -> RunOptions:
        """These options with the passes narrowed for elevation ``el_deg`` (deg)."""
        cos_el = math.cos(math.radians(el_deg))
        cap = self.max_az_step_arcsec * cos_el / self.point.beam
        width = min(self.point.width, cap)
        return dataclasses.replace(
            self,
            point=dataclasses.replace(self.point, width=width),
            search_width=min(self.search_width, max(cap, width)),
        )


class SessionInterrupted(PointingError):
    """Ctrl-C (or SIGTERM) during the session: the antenna was stopped."""

    def __init__(self, measured: int, asked: int, csv_path: Path) -> None:
        super().__init__(
            f"interrupted: the antenna stopped; {measured} of {asked} sources measured, "
            f"kept in {csv_path}"
        )
        self.measured = measured


def _status(client: Requester) -> dict[str, Any]:
    answer = client.request({"cmd": "status"})
    if not answer.get("ok"):
        raise PointingError(f"status: the daemon refused: {answer.get('error')}")
    status: dict[str, Any] = answer["status"]
    return status


def where_antenna(client: Requester) -> tuple[float, float] | None:
    """The beam's ideal az/el now (deg), or None before the encoders are known."""
    axes = _status(client)["axes"]
    az, el = axes["az"]["ideal_deg"], axes["el"]["ideal_deg"]
    return None if az is None or el is None else (float(az), float(el))


def _fault(status: dict[str, Any]) -> str | None:
    fault = status.get("fault")
    return None if fault is None else str(fault.get("reason", fault))


def wait_on_source(
    client: Requester,
    options: RunOptions,
    sleep: Callable[[float], None],
    clock: Callable[[], float],
) -> None:
    """Until the beam is within ``on_source_arcsec`` of the track on both axes
    (twice running, 0.5 s apart), then ``settle_s``; PointingError naming
    the mode, the fault or the distance when it does not get there."""
    end = clock() + options.slew_timeout_s
    near = 0
    last = "no reading"
    while clock() < end:
        status = _status(client)
        fault = _fault(status)
        if fault is not None:
            raise PointingError(f"a fault is latched: {fault}")
        if status["mode"] != "track":
            sky = status.get("sky") or {}
            raise PointingError(
                f"the mode is {status['mode']}, not track"
                + (f": {sky['ended']}" if sky.get("ended") else "")
            )
        az, el = status["axes"]["az"], status["axes"]["el"]
        if None not in (az["ideal_deg"], az["target_deg"], el["ideal_deg"], el["target_deg"]):
            cos_el = math.cos(math.radians(el["target_deg"]))
            d_az = (az["ideal_deg"] - az["target_deg"]) * cos_el * 3600.0
            d_el = (el["ideal_deg"] - el["target_deg"]) * 3600.0
            last = f"{d_az:+.1f}, {d_el:+.1f} arcsec from the track"
            near = near + 1 if max(abs(d_az), abs(d_el)) <= options.on_source_arcsec else 0
            if near >= 2:
                sleep(options.settle_s)
                return
        sleep(0.5)
    raise PointingError(f"not on the source after {options.slew_timeout_s:g} s ({last})")


def _answer(client: Requester, req: dict[str, Any]) -> dict[str, Any]:
    answer = client.request(req)
    if not answer.get("ok"):
        raise PointingError(f"{req['cmd']}: the daemon refused: {answer.get('error')}")
    return answer


def offsets_in_force(client: Requester) -> tuple[float, float]:
    """The main drive offsets in force (deg, encoder frame: az on the axis)."""
    o = _status(client)["in_force"]["offsets_deg"]
    return float(o["az"]), float(o["el"])


def set_offsets(client: Requester, az_deg: float, el_deg: float) -> None:
    """The main drive offsets (deg, on the axes), absolute."""
    for axis, value in (("az", az_deg), ("el", el_deg)):
        _answer(client, {"cmd": "offset", "axis": axis, "mode": "absolute", "value": value})


def one_pass(
    client: Requester,
    axis: str,
    half: float,
    beam: float,
    sleep: Callable[[float], None],
    clock: Callable[[], float],
    settle: float = 2.0,
) -> PassFit:
    """One sweep of ``axis`` from ``-half`` to ``+half`` (arcsec on the sky, half a
    beam a second) and its fit: the peak-up's pass (``ctl point``'s, once)."""
    rate = beam / 2.0
    duration = 2.0 * half / rate
    last = _answer(client, {"cmd": "power", "limit": 0})["last"]
    req = {"cmd": "sweep", "axis": axis, "start": -half, "rate": rate, "duration": duration,
           "settle": settle}  # fmt: skip
    try:
        end = float(_answer(client, req)["end_wall"])
        sleep(max(0.0, end - clock()) + 0.3)
        power = _answer(client, {"cmd": "power", "since": last})
    finally:
        client.request({"cmd": "sweep", "clear": True})
    xs, ps, _ = _pass_points(power["rows"], power["fields"], axis, end - duration, end)
    return fit_pass(axis, xs, ps, beam)


def peak_up(
    client: Requester,
    options: RunOptions,
    el_deg: float,
    sleep: Callable[[float], None],
    clock: Callable[[], float],
) -> str:
    """Find the source when the cross-scans missed it: rounds of a wide
    elevation pass then a wide azimuth pass (``search_width`` beams), each
    found offset set as the main drive offset at once, until both axes moved
    less than a quarter beam; what it found, or PointingError."""
    beam = options.point.beam
    half = options.search_width * beam
    cos_el = math.cos(math.radians(el_deg))
    found = {"az": False, "el": False}
    for _ in range(options.search_rounds):
        moved = 0.0
        for axis in ("el", "az"):
            fit = one_pass(client, axis, half, beam, sleep, clock)
            if fit.rejected is not None:
                continue
            az, el = offsets_in_force(client)
            before = az * 3600.0 * cos_el if axis == "az" else el * 3600.0
            moved = max(moved, abs(fit.offset - before))
            found[axis] = True
            if axis == "az":
                set_offsets(client, fit.offset / cos_el / 3600.0, el)
            else:
                set_offsets(client, az, fit.offset / 3600.0)
        if all(found.values()) and moved < 0.25 * beam:
            az, el = offsets_in_force(client)
            return f"peaked up at {az * 3600 * cos_el:+.0f}, {el * 3600:+.0f} arcsec on the sky"
    missing = [a for a, f in found.items() if not f]
    raise PointingError(
        f"the peak-up over +-{options.search_width:g} beams found "
        + (f"no {' or '.join(missing)} peak" if missing else "no stable peak")
        + f" in {options.search_rounds} rounds"
    )


def measure(
    client: Requester,
    options: RunOptions,
    el_deg: float,
    sleep: Callable[[float], None],
    clock: Callable[[], float],
) -> tuple[PointResult, str]:
    """``ctl point``'s cross-scans; when they miss, a :func:`peak_up` and again."""
    try:
        return point(client, options.point, lambda line: None, sleep, clock), ""
    except PointingError as err:
        if "survived" not in str(err):
            raise
        first = str(err)
    try:
        said = peak_up(client, options, el_deg, sleep, clock)
    except PointingError as err:
        raise PointingError(f"{first}; {err}") from None
    return point(client, options.point, lambda line: None, sleep, clock), said


def _line(k: int, n: int, m: Measured) -> str:
    head = f"[{k}/{n}] {m.pick.source.name}: az {m.pick.az:.2f} el {m.pick.el:.2f} deg: "
    r = m.result
    if r is None:
        return head + m.why
    return head + (
        f"offset az {r.offset_az:+.2f} +- {r.sigma_az:.2f}, el {r.sky['el'].offset:+.2f} +- "
        f"{r.sky['el'].sigma:.2f} arcsec (on the axes), beam {r.sky['az'].width:.1f} x "
        f"{r.sky['el'].width:.1f} arcsec" + (f" ({m.note})" if m.note else "")
    )


def observe(
    client: Requester,
    choice: Choice,
    csv_path: Path,
    options: RunOptions,
    say: Say = print,
    sleep: Callable[[float], None] = time.sleep,
    clock: Callable[[], float] = time.time,
) -> list[Measured]:
    """Track and cross-scan each chosen source, appending each measured one to
    ``csv_path`` as it finishes; one line each on ``say``. A fault stops the
    session (PointingError, the CSV kept); Ctrl-C stops the antenna and
    raises :class:`SessionInterrupted`."""
    out: list[Measured] = []
    n = len(choice.picks)
    original = offsets_in_force(client)
    carried: tuple[float, float] | None = None
    """The last measured source's offsets on the sky (arcsec): the next one starts there."""
    try:
        for k, pick in enumerate(choice.picks, start=1):
            m = Measured(pick)
            answer = client.request({"cmd": "track", "target": pick.source.track})
            if not answer.get("ok"):
                m.why = f"skipped: the daemon refused the track: {answer.get('error')}"
            else:
                try:
                    if carried is not None:
                        cos_el = math.cos(math.radians(pick.el))
                        set_offsets(client, carried[0] / cos_el / 3600.0, carried[1] / 3600.0)
                    wait_on_source(client, options, sleep, clock)
                    here = options.at(pick.el)
                    m.result, m.note = measure(client, here, pick.el, sleep, clock)
                    carried = (m.result.sky["az"].offset, m.result.sky["el"].offset)
                except PointingError as err:
                    m.why = f"rejected: {err}"
                    fault = _fault(_status(client))
                    if fault is not None:
                        out.append(m)
                        say(_line(k, n, m))
                        raise PointingError(
                            f"session stopped at source {k} of {n}: a fault is latched: "
                            f"{fault}; {sum(x.result is not None for x in out)} measured, "
                            f"kept in {csv_path}"
                        ) from None
            if m.result is not None:
                append_session(csv_path, m.result)
            out.append(m)
            say(_line(k, n, m))
    except KeyboardInterrupt:
        raise SessionInterrupted(sum(x.result is not None for x in out), n, csv_path) from None
    finally:
        # stopped, and the offsets back as they were: what the session measured goes
        # into the model (a daemon gone meanwhile: the error that said so stands)
        with contextlib.suppress(ClientError, OSError):
            client.request({"cmd": "stop"})
            for axis, value in zip(("az", "el"), original, strict=True):
                client.request({"cmd": "offset", "axis": axis, "mode": "absolute", "value": value})
    return out


@dataclass(frozen=True)
class Verdict:
    """The load rule's figures (arcsec RMS on the sky over the session's
    sources) and whether the candidate is better."""

    in_force_rms: float
    candidate_loo_rms: float
    better: bool

    def describe(self) -> str:
        cmp = "<" if self.better else ">="
        return (
            f"candidate {self.candidate_loo_rms:.2f} arcsec RMS left-one-out {cmp} the model "
            f"in force's {self.in_force_rms:.2f} arcsec measured"
        )


def _sky_rms(az_sky: Any, el: Any) -> float:
    return float(np.sqrt(np.mean(np.concatenate([az_sky, el]) ** 2)))


def judge(session: Session, terms: tuple[str, ...]) -> Verdict:
    """The load rule (module docstring) for a fit of ``terms`` to ``session``."""
    n = len(session)
    cos_el = np.cos(np.radians(session.el))
    raz, rel = np.empty(n), np.empty(n)
    for i in range(n):
        keep = np.arange(n) != i
        part = Session(
            session.az[keep],
            session.el[keep],
            session.offset_az[keep],
            session.offset_el[keep],
            session.weight[keep],
            f"{session.source} without row {i}",
        )
        fit = fit_model(part, terms)
        coef = np.array([fit.values[t] for t in terms])
        a_az, a_el = design(session.az[i : i + 1], session.el[i : i + 1], terms)
        raz[i] = (session.offset_az[i] - float((a_az @ coef)[0])) * cos_el[i]
        rel[i] = session.offset_el[i] - float((a_el @ coef)[0])
    before = _sky_rms(session.offset_az * cos_el, session.offset_el)
    loo = _sky_rms(raz, rel)
    return Verdict(before, loo, loo < before)


def last_rows(path: Path, count: int) -> Session:
    """The last ``count`` rows of the session CSV at ``path`` (this run's)."""
    s = load_session(path)
    k = len(s) - count
    return Session(
        s.az[k:],
        s.el[k:],
        s.offset_az[k:],
        s.offset_el[k:],
        s.weight[k:],
        f"{path} (its last {count} rows)",
        s.lines[k:],
    )


@dataclass(frozen=True)
class Fitted:
    """The fit and the load rule's verdict."""

    fit: ModelFit
    verdict: Verdict


def fit_session(
    session: Session,
    base: PointingModel,
    auto: bool,
    criterion: str = "bic",
    terms: tuple[str, ...] | None = None,
) -> Fitted:
    """``pointing fit``'s fit on top of ``base`` (the model in force): ``terms``
    (default :data:`~.fit.DEFAULT_TERMS`), or with ``auto`` the automatic
    choice from ``terms`` (default every term); then the load rule on the
    terms it used."""
    if auto:
        fit = select_terms(session, base, terms or FITTABLE, criterion=criterion)
    else:
        fit = fit_model(session, terms or DEFAULT_TERMS, base)
    return Fitted(fit, judge(session, fit.terms))


def load_if_better(client: Requester, fitted: Fitted) -> tuple[bool, str]:
    """Load the fitted model into the daemon if the verdict says better: (loaded, why)."""
    if not fitted.verdict.better:
        return False, f"not loaded: {fitted.verdict.describe()}"
    params = fitted.fit.model.nonzero()
    answer = client.request({"cmd": "pointing_model", "mode": "new", "params": params})
    if not answer.get("ok"):
        return False, f"not loaded: the daemon refused it: {answer.get('error')}"
    return True, f"loaded: {fitted.verdict.describe()}"


def model_in_force(client: Requester) -> PointingModel:
    """The daemon's pointing model now (its status' in_force.model_arcsec)."""
    params = _status(client)["in_force"]["model_arcsec"]
    return PointingModel.from_mapping({k: float(v) for k, v in params.items()})
