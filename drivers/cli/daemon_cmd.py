"""``baldwin daemon --config FILE``: the pointing computer."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from ..daemon.config import load_config
from ..daemon.run import Daemon
from .signals import stop_on_signals


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "daemon",
        help="run the pointing computer (see the config format in drivers/daemon/config.py)",
    )
    p.add_argument("--config", type=Path, required=True, help="the TOML config file")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    logging.getLogger().setLevel(logging.INFO)
    config = load_config(args.config)
    daemon = Daemon(config)
    print(
        f"baldwin daemon: {daemon.link.name}, control socket {config.socket}"
        + (f", tcp 127.0.0.1:{daemon.server.tcp_address[1]}" if daemon.server.tcp_address else ""),
        flush=True,
    )
    with stop_on_signals() as stop:
        daemon.stop = stop
        daemon.run()
    return 0
