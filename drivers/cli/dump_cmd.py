"""``baldwin dump``: a live view of the bus, a line per frame or stats a second."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from ..dump import TYPE_NAMES, Decorator, Stats, wanted
from ..link import SerialLink, add_link_arguments, open_link
from .args import node_id
from .decode_cmd import load_tables
from .signals import stop_on_signals


def add_parser(sub: Any) -> None:
    p = sub.add_parser("dump", help="live view of the bus: candump-style lines, decoded")
    add_link_arguments(p)
    p.add_argument(
        "--node",
        type=node_id,
        action="append",
        default=[],
        help="only this node (repeatable)",
    )
    p.add_argument(
        "--type",
        choices=sorted(TYPE_NAMES),
        action="append",
        default=[],
        help="only this message type (repeatable)",
    )
    p.add_argument(
        "--table",
        type=Path,
        action="append",
        default=[],
        help="correction table, once per axis (the 'corrected' column)",
    )
    p.add_argument("--stats", action="store_true", help="per-node statistics once a second")
    p.add_argument("--count", type=int, help="stop after this many lines")
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    tables = load_tables(args.table)
    link = open_link(args)
    with stop_on_signals() as stop_event:
        return _run(args, tables, link, stop_event)


def _run(args: argparse.Namespace, tables: Any, link: Any, stop_event: Any) -> int:
    stop = False
    nodes = set(args.node)
    types = {TYPE_NAMES[t] for t in args.type}
    decorator = Decorator(tables)
    stats = Stats(65536 if isinstance(link, SerialLink) else 256)
    start = last = time.monotonic()
    printed = 0
    out = sys.stdout
    try:
        while not stop and not stop_event.is_set():
            now = time.monotonic()
            if args.duration is not None and now - start >= args.duration:
                break
            for frame in link.recv(0.1):
                if not wanted(frame, nodes, types):
                    continue
                if args.stats:
                    stats.add(frame)
                    continue
                out.write(decorator.line(frame) + "\n")
                printed += 1
                if args.count is not None and printed >= args.count:
                    stop = True
                    break
            if args.stats and time.monotonic() - last >= 1.0:
                now = time.monotonic()
                out.write(stats.report(now - last) + "\n")
                out.flush()
                last = now
        out.flush()
    finally:
        link.close()
    return 0
