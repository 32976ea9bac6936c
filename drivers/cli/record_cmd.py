"""``baldwin record OUT``: every frame of the bus to a file, losing nothing."""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path
from typing import Any

from ..link import add_link_arguments, open_link
from ..recorder import CAN_WRITE_SUFFIXES, SERIAL_WRITE_SUFFIXES, Recorder
from .signals import stop_on_signals


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "record",
        help="record every frame to a file",
        description=f"CAN: {' '.join(CAN_WRITE_SUFFIXES)} (python-can writers); serial: "
        f"{' '.join(SERIAL_WRITE_SUFFIXES)} (.sercap keeps the times)",
    )
    p.add_argument("output", type=Path)
    add_link_arguments(p)
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    link = open_link(args)
    with stop_on_signals() as stop:
        return _run(args, link, stop)


def _run(args: argparse.Namespace, link: Any, stop: threading.Event) -> int:
    try:
        recorder = Recorder(link, args.output)
        recorder.start()
        print(f"recording {link.name} to {args.output}", file=sys.stderr, flush=True)
        try:
            recorder.run(args.duration, stop)
        finally:
            stats = recorder.stop()
    finally:
        link.close()
    print(
        f"recorded {stats.written} of {stats.received} "
        f"{'frames' if args.output.suffix.lower() in CAN_WRITE_SUFFIXES else 'chunks'} "
        f"({stats.bytes} data bytes) to {args.output}",
        file=sys.stderr,
        flush=True,
    )
    return 0
