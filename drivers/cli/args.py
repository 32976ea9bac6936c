"""Argument types shared by the subcommands."""

from __future__ import annotations

import argparse


def node_id(text: str) -> int:
    """A node id, decimal or 0x-hex, 1..127 (ICD section 1)."""
    try:
        value = int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"node id: expected 1..127 (e.g. 17 or 0x11), got {text!r}"
        ) from None
    if not 1 <= value <= 127:
        raise argparse.ArgumentTypeError(f"node id must be 1..127, got {text}")
    return value
