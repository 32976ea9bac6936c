"""``baldwin table``: fit, show and plot correction tables."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from ..table import load_table


def add_parser(sub: Any) -> None:
    p = sub.add_parser("table", help="correction tables: fit, show, plot")
    tsub = p.add_subparsers(dest="table_command", required=True, metavar="ACTION")
    show = tsub.add_parser("show", help="print a table, its metadata and harmonics")
    show.add_argument("table", type=Path)
    show.add_argument("--json", action="store_true", help="machine-readable output")
    show.set_defaults(func=run_show)


def run_show(args: argparse.Namespace) -> int:
    table = load_table(args.table)
    m = table.meta
    harmonics = table.harmonics()
    if args.json:
        print(
            json.dumps(
                {
                    "file": str(args.table),
                    "axis": m.axis,
                    "node": m.node,
                    "encoder_serial": m.encoder_serial,
                    "created": m.created,
                    "method": m.method,
                    "scans": list(m.scans),
                    "residual_counts_rms": m.residual_counts_rms,
                    "max_slope": table.max_slope,
                    "values": table.values.tolist(),
                    "harmonics_counts": harmonics[:65].tolist(),
                },
                indent=2,
            )
        )
        return 0
    print(f"table {args.table}")
    print(f"  axis {m.axis}  node 0x{m.node:02X}  encoder {m.encoder_serial or '-'}")
    print(
        f"  created {m.created}  method {m.method}  residual {m.residual_counts_rms:.4f} counts RMS"
    )
    print(f"  scans: {', '.join(m.scans) or '-'}")
    print(f"  peak |T| {abs(table.values).max():.4f} counts, max dT/dr {table.max_slope:.4f}")
    strongest = sorted(range(1, 65), key=lambda k: -harmonics[k])[:8]
    print(
        "  strongest harmonics (k: counts): "
        + ", ".join(f"{k}: {harmonics[k]:.4f}" for k in sorted(strongest))
    )
    print("  T(r mod 128), counts:")
    for i in range(0, 128, 8):
        print(f"  {i:3d}: " + " ".join(f"{v:+8.4f}" for v in table.values[i : i + 8]))
    return 0
