"""Counter tracking per identifier: lost frames, repeats, out-of-order frames.

Counters count modulo 256 (CAN) or 65536 (serial). A step of +1 is in order;
0 is a repeat; +2..+modulus/2 means ``step - 1`` frames were lost; a step
backwards (more than half the modulus forward) is an out-of-order (late)
frame, which does not move the tracked counter (and, since its gap was
counted lost when the gap appeared, takes one back off the lost total).
"""

from __future__ import annotations

import enum
from collections.abc import Hashable
from dataclasses import dataclass


class CounterVerdict(enum.Enum):
    """What one counter value says about the stream of its identifier."""

    FIRST = "first"
    IN_ORDER = "in_order"
    LOST = "lost"
    REPEAT = "repeat"
    OUT_OF_ORDER = "out_of_order"


@dataclass(frozen=True, slots=True)
class CounterEvent:
    """The verdict for one frame; ``lost`` is the number of frames missing
    before it (only for LOST), ``behind`` how far back a late frame is."""

    verdict: CounterVerdict
    lost: int = 0
    behind: int = 0


@dataclass
class CounterStats:
    """Running totals for one identifier."""

    received: int = 0
    lost: int = 0
    repeats: int = 0
    out_of_order: int = 0


class CounterTracker:
    """Tracks the counter of every key (identifier, or (type, node)) seen."""

    def __init__(self, modulus: int = 256) -> None:
        if modulus < 4:
            raise ValueError(f"counter modulus must be >= 4, got {modulus}")
        self.modulus = modulus
        self._last: dict[Hashable, int] = {}
        self.stats: dict[Hashable, CounterStats] = {}

    def update(self, key: Hashable, counter: int) -> CounterEvent:
        """Account for a frame of ``key`` carrying ``counter``."""
        stats = self.stats.get(key)
        if stats is None:
            stats = self.stats[key] = CounterStats()
        stats.received += 1
        last = self._last.get(key)
        if last is None:
            self._last[key] = counter
            return CounterEvent(CounterVerdict.FIRST)
        step = (counter - last) % self.modulus
        if step == 1:
            self._last[key] = counter
            return CounterEvent(CounterVerdict.IN_ORDER)
        if step == 0:
            stats.repeats += 1
            return CounterEvent(CounterVerdict.REPEAT)
        if step <= self.modulus // 2:
            self._last[key] = counter
            stats.lost += step - 1
            return CounterEvent(CounterVerdict.LOST, lost=step - 1)
        stats.out_of_order += 1
        if stats.lost:
            stats.lost -= 1  # it was counted lost when the gap appeared; it came late
        return CounterEvent(CounterVerdict.OUT_OF_ORDER, behind=self.modulus - step)

    def reset(self, key: Hashable | None = None) -> None:
        """Forget ``key`` (or every key): its next frame counts as the first."""
        if key is None:
            self._last.clear()
        else:
            self._last.pop(key, None)
