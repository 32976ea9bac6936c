"""``baldwin ctl COMMAND``: the daemon's client, for people and scripts."""

from __future__ import annotations

import argparse
import csv
import json
import socket
import sys
from pathlib import Path
from typing import Any

from ..daemon.server import request

DEFAULT_SOCKET = "/run/baldwin/control.sock"


def add_parser(sub: Any) -> None:
    p = sub.add_parser("ctl", help="send a command to the daemon")
    p.add_argument("--socket", default=DEFAULT_SOCKET)
    p.add_argument("--json", action="store_true", help="print the raw JSON response")
    c = p.add_subparsers(dest="ctl_command", required=True, metavar="COMMAND")
    g = c.add_parser("goto", help="go to an ideal position")
    g.add_argument("az", type=float)
    g.add_argument("el", type=float)
    t = c.add_parser("track", help="load a program track (CSV t,az,el or JSON [[t,az,el],...])")
    t.add_argument("file", type=Path)
    t.add_argument("--append", action="store_true")
    s = c.add_parser("scan", help="constant-velocity scan of one axis")
    s.add_argument("axis", choices=("az", "el"))
    s.add_argument("rate", type=float, help="deg/s")
    for name in ("stop", "stow", "reset", "status"):
        c.add_parser(name)
    sub_ = c.add_parser("subscribe", help="stream status lines")
    sub_.add_argument("--count", type=int, help="stop after this many")
    m = c.add_parser("model", help="pointing model: --default or P1=.. P2=..")
    m.add_argument("params", nargs="*")
    m.add_argument("--default", action="store_true")
    mt = c.add_parser("meteo", help="refraction: --default or R0 B1 B2")
    mt.add_argument("values", nargs="*", type=float)
    mt.add_argument("--default", action="store_true")
    pc = c.add_parser("correction", help="manual pointing correction (deg)")
    pc.add_argument("axis", choices=("az", "el"))
    pc.add_argument("mode", choices=("relative", "absolute"))
    pc.add_argument("value", type=float)
    o = c.add_parser("offset", help="main drive offset (deg)")
    o.add_argument("axis", choices=("az", "el"))
    o.add_argument("mode", choices=("relative", "absolute", "clear"))
    o.add_argument("value", type=float, nargs="?", default=0.0)
    lt = c.add_parser("load-table", help="load a correction table")
    lt.add_argument("axis", choices=("az", "el"))
    lt.add_argument("file", type=Path)
    p.set_defaults(func=run)


def _track_points(path: Path) -> list[list[float]]:
    text = path.read_text()
    if text.lstrip().startswith("["):
        points: list[list[float]] = json.loads(text)
        return points
    rows = [r for r in csv.reader(text.splitlines()) if r and not r[0].startswith("#")]
    if rows and not rows[0][0].replace(".", "", 1).replace("-", "", 1).isdigit():
        rows = rows[1:]  # a header
    return [[float(x) for x in r[:3]] for r in rows]


def build_request(args: argparse.Namespace) -> dict[str, Any]:
    cmd = args.ctl_command
    if cmd == "goto":
        return {"cmd": "goto", "az": args.az, "el": args.el}
    if cmd == "track":
        return {
            "cmd": "track",
            "mode": "append" if args.append else "new",
            "points": _track_points(args.file),
        }
    if cmd == "scan":
        return {"cmd": "scan", "axis": args.axis, "rate": args.rate}
    if cmd == "model":
        if args.default:
            return {"cmd": "pointing_model", "mode": "default"}
        params = {}
        for item in args.params:
            name, _, value = item.partition("=")
            params[name.upper()] = float(value)
        return {"cmd": "pointing_model", "mode": "new", "params": params}
    if cmd == "meteo":
        if args.default:
            return {"cmd": "meteo", "mode": "default"}
        if len(args.values) != 3:
            raise ValueError("meteo: expected R0 B1 B2 (arcsec, deg, deg) or --default")
        r0, b1, b2 = args.values
        return {"cmd": "meteo", "mode": "new", "r0": r0, "b1": b1, "b2": b2}
    if cmd == "correction":
        return {
            "cmd": "pointing_correction",
            "axis": args.axis,
            "mode": args.mode,
            "value": args.value,
        }
    if cmd == "offset":
        return {"cmd": "offset", "axis": args.axis, "mode": args.mode, "value": args.value}
    if cmd == "load-table":
        return {"cmd": "load_table", "axis": args.axis, "file": str(args.file.resolve())}
    return {"cmd": cmd}


def run(args: argparse.Namespace) -> int:
    req = build_request(args)
    try:
        if req["cmd"] == "subscribe":
            return _subscribe(args)
        response = request(args.socket, req)
    except (TimeoutError, OSError) as err:
        raise OSError(f"cannot reach the daemon at {args.socket}: {err}") from err
    if args.json:
        print(json.dumps(response, indent=2))
    elif response.get("ok"):
        body = {k: v for k, v in response.items() if k != "ok"}
        print(json.dumps(body, indent=2) if body else "ok")
    if not response.get("ok"):
        print(f"error: {response.get('error')}", file=sys.stderr)
        return 1
    return 0


def _subscribe(args: argparse.Namespace) -> int:
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.connect(args.socket)
        s.sendall(b'{"cmd": "subscribe"}\n')
        f = s.makefile("r")
        f.readline()
        for n, line in enumerate(f, start=1):
            print(line.rstrip(), flush=True)
            if args.count is not None and n >= args.count:
                break
    return 0
