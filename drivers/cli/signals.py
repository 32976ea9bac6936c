"""Ctrl-C and SIGTERM: the one rule of every ``baldwin`` command.

* A command that runs until it is stopped (``daemon``, ``sim``, ``dump``,
  ``record``, ``tango``, ``metrics``, ``monitor``, ``ctl subscribe``) takes
  SIGINT (Ctrl-C) or SIGTERM as its ordinary end, as can-utils' candump,
  python-can's ``can.logger`` and every systemd service do: it finishes its
  work (files flushed and closed, bus shut down, its summary said) and exits
  0. :func:`stop_on_signals` turns the signals into an event it watches.
* A command that ends by itself (``decode``, ``replay``, ``table``,
  ``pointing``, ``protocol``, ``bench``, every other ``ctl`` request) was
  cut short: it says ``interrupted`` (and how far it got, where that means
  something) and ends *by the signal*, as Python's own default does, so the
  shell sees 130 (128 + SIGINT; SIGTERM: 143) and a script or a loop that
  runs it stops too (a shell goes on after a child that merely exits 130).
  :func:`interrupt_on_signals` raises :class:`Interrupted` for both signals.

The previous handlers come back when a block ends, so calling a command
in-process (tests, the bench) leaves the caller's signals as they were.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator
from types import FrameType

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM while a command that ends by itself ran. ``said``:
    the command has said so itself (with how far it got)."""

    def __init__(self, signum: int = signal.SIGINT, said: bool = False) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.said = said


class Stop(threading.Event):
    """Set by SIGINT or SIGTERM; ``signum`` says which (0 until then)."""

    def __init__(self) -> None:
        super().__init__()
        self.signum = 0


def _swap(handler: signal.Handlers | object) -> dict[int, object] | None:
    if threading.current_thread() is not threading.main_thread():
        return None  # signals only reach the main thread
    previous: dict[int, object] = {s: signal.getsignal(s) for s in SIGNALS}
    for s in SIGNALS:
        signal.signal(s, handler)  # type: ignore[arg-type]
    return previous


def _restore(previous: dict[int, object] | None) -> None:
    for s, handler in (previous or {}).items():
        signal.signal(s, handler)  # type: ignore[arg-type]


@contextlib.contextmanager
def stop_on_signals() -> Iterator[Stop]:
    """A :class:`Stop` set by SIGINT or SIGTERM while the block runs: for the
    commands that run until stopped."""
    stop = Stop()

    def handler(signum: int, frame: FrameType | None) -> None:
        stop.signum = stop.signum or signum
        stop.set()

    previous = _swap(handler)
    try:
        yield stop
    finally:
        _restore(previous)


@contextlib.contextmanager
def interrupt_on_signals() -> Iterator[None]:
    """:class:`Interrupted` raised in the main thread by SIGINT or SIGTERM while
    the block runs (SIGTERM too: a command cut short by it cleans up as for
    Ctrl-C, its temporary files removed by their ``finally``)."""

    def handler(signum: int, frame: FrameType | None) -> None:
        raise Interrupted(signum)

    previous = _swap(handler)
    try:
        yield
    finally:
        _restore(previous)


def end_by_signal(signum: int) -> None:
    """End this process by ``signum`` with its default action (it does not
    return): the parent sees the process killed by the signal, a shell
    ``$?`` of 128 + signum, and a shell script running it stops as it would
    for a program that never caught the signal."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    signal.signal(signum, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signum})
    os.kill(os.getpid(), signum)
    os._exit(128 + signum)  # pragma: no cover (the signal ends us before)
