"""``baldwin pointing session --sources N [--auto] [--load]``: a pointing
session by cross-scans through the daemon (:mod:`baldwin.drivers.sky.session_run`)."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path
from typing import Any

from ..client import ClientError, ControlClient
from ..daemon.config import DaemonConfig, load_config
from ..errors import PointingError
from ..pointing.fit import DEFAULT_TERMS
from ..pointing.modelfile import model_document, save_model
from ..pointing.point import PointOptions
from ..pointing.select import CRITERIA, DEFAULT_CRITERION
from ..sky import Site
from ..sky.session_run import (
    Limits,
    RunOptions,
    SessionInterrupted,
    choose,
    fit_session,
    last_rows,
    load_if_better,
    model_in_force,
    observe,
    project_catalogue,
    read_catalogue,
    where_antenna,
)
from .args import finite_float, output_file, positive_float, positive_int
from .signals import Interrupted

EL_MARGIN_DEG = 10.0
"""The session's lowest elevation is the daemon's sky.min_el_deg plus this (deg)."""
SLEW_ALLOWANCE_S = 60.0
"""Time (s) allowed per source for its slew and settling, in the visibility window."""


def add_session(psub: Any) -> None:
    s = psub.add_parser(
        "session",
        help="choose N sources over the visible sky, cross-scan each through the daemon, "
        "fit the model (and --load it if it does better)",
        description="Choose N sources of the catalogue spread over the visible sky (Halton "
        "cells in azimuth and sin El, the nearest source to each; above the daemon's "
        "sky.min_el_deg plus 10 deg and below --max-el for the whole session, away from "
        "the Sun by sky.sun_avoidance_deg), track and cross-scan each through the daemon "
        "(ctl track, then ctl point), append each to the session CSV as it finishes, fit "
        "the model on top of the one in force and, with --load, load it only if its "
        "leave-one-out error is below the error measured with the model in force. Ctrl-C "
        "stops the antenna and keeps what was measured. See docs/pointing.md.",
    )
    s.add_argument("--sources", type=positive_int, required=True, help="how many sources")
    s.add_argument("--auto", action="store_true", help="choose the terms (pointing fit --auto)")
    s.add_argument(
        "--terms",
        help=f"the terms to fit (default pointing fit's, {','.join(DEFAULT_TERMS)}); with --auto "
        "the pool to choose from (default every term)",
    )
    s.add_argument("--criterion", choices=CRITERIA, default=DEFAULT_CRITERION)
    s.add_argument("--load", action="store_true", help="load the model if it does better")
    s.add_argument(
        "--session",
        type=Path,
        default=Path("pointing-session.csv"),
        help="session CSV to append to (default pointing-session.csv; the fit uses this "
        "run's rows)",
    )
    s.add_argument("-o", "--output", type=output_file, help="model file to write")
    s.add_argument("--socket", help="the daemon's control socket (as ctl's)")
    s.add_argument(
        "--config",
        type=Path,
        help="the daemon's config: its socket, site, sky.min_el_deg and sky.sun_avoidance_deg",
    )
    s.add_argument(
        "--catalogue",
        type=Path,
        help="a CSV name,aliases,ra_hms,dec_dms instead of the project's (tracked by radec)",
    )
    s.add_argument("--min-el", type=finite_float, help="deg (default sky.min_el_deg + 10)")
    s.add_argument("--max-el", type=finite_float, default=85.0, help="deg (default 85)")
    s.add_argument("--passes", type=positive_int, default=2, help="passes per axis (2)")
    s.add_argument("--width", type=positive_float, default=2.5, help="half a pass, beams")
    s.add_argument("--beam", type=positive_float, default=84.3, metavar="ARCSEC")
    s.add_argument("--seeing", type=finite_float, default=1.0, metavar="ARCSEC")
    s.add_argument("--timeout", type=positive_float, default=10.0, help="per request, s")
    s.add_argument("--json", action="store_true", help="the outcome as JSON on stdout")
    s.set_defaults(func=run_session)


def _config(args: argparse.Namespace) -> DaemonConfig:
    return load_config(args.config) if args.config else DaemonConfig()


def _socket(args: argparse.Namespace) -> str:
    from .ctl_cmd import find_socket

    return find_socket(argparse.Namespace(socket=args.socket, config=args.config))


def run_session(args: argparse.Namespace) -> int:
    config = _config(args)
    site = Site(config.site.latitude_deg, config.site.longitude_deg, config.site.height_m)
    min_el = args.min_el if args.min_el is not None else config.sky.min_el_deg + EL_MARGIN_DEG
    if not 0.0 <= min_el < args.max_el <= 90.0:
        raise PointingError(
            f"session: expected 0 <= --min-el < --max-el <= 90 deg, got {min_el:g}, {args.max_el:g}"
        )
    options = RunOptions(PointOptions(width=args.width, passes=args.passes, beam=args.beam,
                                      seeing=args.seeing))  # fmt: skip
    po = options.point
    per_source = (
        SLEW_ALLOWANCE_S
        + options.settle_s
        + po.passes * 2 * (po.settle + 2.0 * po.width * po.beam / (po.rate or po.beam / 2.0))
    )
    window = max(config.sky.horizon_s, args.sources * per_source)
    limits = Limits(min_el, args.max_el, config.sky.sun_avoidance_deg, window)
    catalogue = read_catalogue(args.catalogue) if args.catalogue else project_catalogue()
    client = ControlClient(_socket(args), args.timeout)
    say = (lambda line: print(line, file=sys.stderr)) if args.json else print
    try:
        choice = choose(catalogue, args.sources, time.time(), site, limits, where_antenna(client))
        base = model_in_force(client)
    except ClientError as err:
        raise OSError(f"cannot reach the daemon: {err}") from err
    if choice.ineligible:
        say(
            f"{len(choice.ineligible)} of {len(catalogue)} catalogue sources not eligible: "
            + "; ".join(f"{k} ({v})" for k, v in choice.ineligible.items())
        )
    if len(choice.picks) < args.sources:
        say(f"only {len(choice.picks)} sources are eligible, {args.sources} asked")
    say(
        f"session: {len(choice.picks)} sources, el {min_el:g}..{args.max_el:g} deg over "
        f"{window:.0f} s, {limits.sun_deg:g} deg from the Sun; appending to {args.session}"
    )
    try:
        measured = observe(client, choice, args.session, options, say)
    except SessionInterrupted as err:
        print(f"error: session: {err}", file=sys.stderr)
        raise Interrupted(signal.SIGINT, said=True) from None
    except ClientError as err:
        raise OSError(f"cannot reach the daemon: {err}") from err
    done = [m for m in measured if m.result is not None]
    out: dict[str, Any] = {
        "sources": [
            {
                "name": m.pick.source.name,
                "az_deg": m.pick.az,
                "el_deg": m.pick.el,
                "measured": m.result.to_dict() if m.result else None,
                "why": m.why or None,
            }
            for m in measured
        ],
        "measured": len(done),
        "session_csv": str(args.session),
    }
    if not done:
        raise PointingError(f"session: no source measured of {len(measured)} ({args.session})")
    terms = (
        tuple(t.strip().upper() for t in args.terms.split(",") if t.strip()) if args.terms else None
    )
    fitted = fit_session(last_rows(args.session, len(done)), base, args.auto, args.criterion, terms)
    fit = fitted.fit
    say(fit.table())
    loaded, why = False, f"not loaded (no --load): {fitted.verdict.describe()}"
    if args.load:
        loaded, why = load_if_better(client, fitted)
    say(why)
    if args.output:
        save_model(
            args.output,
            model_document(
                fit.model, fit.used, fit.rms_after, str(args.session), fit.terms, fit.sigma,
                "pointing session",
            ),
        )  # fmt: skip
        say(f"wrote {args.output}")
    out.update(
        fit=fit.to_dict(),
        loaded=loaded,
        why=why,
        in_force_rms_arcsec=fitted.verdict.in_force_rms,
        candidate_loo_rms_arcsec=fitted.verdict.candidate_loo_rms,
    )
    if args.json:
        print(json.dumps(out, indent=2))
    return 0
