"""``baldwin decode INPUT``: one JSON object per EncoderSample on stdout.

Fields: t (s), node, counter, coarse (binary, 64-count units), coarse_gray,
sin, cos (ADC counts), amplitude (ADC counts), reading (float counts),
reading20 (int), corrected (float counts; = reading without a table), valid,
reason (null or a short code). A summary goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ..decode import decode_log
from ..errors import TableError
from ..reading import ReadingConfig
from ..recording import FORMATS, read_samples
from ..table import Table, load_table
from .args import node_id


def add_parser(sub: Any) -> None:
    p = sub.add_parser("decode", help="decode a recording into readings, one JSON line a sample")
    p.add_argument("input", type=Path, help="recording: .log .asc .blf .trc .csv .mf4 or serial")
    p.add_argument("--format", choices=FORMATS, default="auto", help="default: by suffix")
    p.add_argument(
        "--table",
        type=Path,
        action="append",
        default=[],
        help="correction table; once per axis (each applies to the node it names)",
    )
    p.add_argument("--node", type=node_id, help="only samples of this EIU node")
    p.add_argument(
        "--sample-rate", type=float, default=1000.0, help="EIU sample rate, Hz (jump check)"
    )
    p.set_defaults(func=run)


def load_tables(paths: list[Path]) -> dict[int, Table]:
    """Tables by the node each names; two tables for one node are refused."""
    tables: dict[int, Table] = {}
    for path in paths:
        table = load_table(path)
        node = table.meta.node
        if node in tables:
            raise TableError(
                f"{path}: a table for node 0x{node:02X} was already given ({tables[node].source})"
            )
        tables[node] = table
    return tables


def run(args: argparse.Namespace) -> int:
    tables = load_tables(args.table)
    log = read_samples(args.input, args.format, args.node)
    decoded = decode_log(log, tables, ReadingConfig(sample_rate_hz=args.sample_rate))
    out = sys.stdout
    lines = []
    for record in decoded.records():
        lines.append(json.dumps(record, separators=(",", ":")))
        if len(lines) >= 4096:
            out.write("\n".join(lines) + "\n")
            lines.clear()
    if lines:
        out.write("\n".join(lines) + "\n")
    out.flush()
    counts = ", ".join(f"{k} {v}" for k, v in sorted(decoded.reason_counts().items()))
    summary = f"{args.input}: {len(decoded)} samples ({counts or 'none'})"
    if log.rejected:
        summary += f"; {log.rejected} serial frames rejected, first: {log.errors[0]}"
    print(summary, file=sys.stderr)
    return 0
