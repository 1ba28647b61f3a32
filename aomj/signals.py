"""Signals for the command line and the bench: SIGTERM and SIGINT become interrupts that stop a
plan or a bench the way Ctrl-C does (the best trajectory so far and every finished run are kept),
and while outputs are written a first signal is held until they are.

Both helpers are no-ops outside the main thread, where Python cannot install signal handlers.
"""

from __future__ import annotations

import signal
import threading
from typing import Any

from aomj.exitcodes import EXIT_SIGINT, EXIT_SIGTERM

__all__ = ["HoldSignals", "Signals", "Terminated"]


class Terminated(KeyboardInterrupt):
    """SIGTERM, delivered as an interrupt so planners stop the same way as on Ctrl-C."""


def _raise_for(signum: int) -> None:
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


class Signals:
    """While a command runs, turn SIGTERM into :class:`Terminated` and SIGINT into
    KeyboardInterrupt (SIGINT only where Python's default handler is in place: a background job
    that ignores it goes on ignoring it), and remember what arrived. :meth:`stopped` tells a
    planner's ``stop`` the same, so a stop requested by a signal holds even where the exception
    is swallowed (raised inside a finalizer, it is only printed)."""

    def __init__(self) -> None:
        self.received: int | None = None
        self._old: dict[int, Any] = {}

    def __enter__(self) -> "Signals":
        if not _main_thread():
            return self

        def on_signal(signum: int, frame: Any) -> None:
            self.received = signum
            _raise_for(signum)

        self._old[signal.SIGTERM] = signal.signal(signal.SIGTERM, on_signal)
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._old[signal.SIGINT] = signal.signal(signal.SIGINT, on_signal)
        return self

    def __exit__(self, *exc: object) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old.clear()

    def stopped(self) -> bool:
        return self.received is not None

    def exit_code(self, interrupted: bool) -> int | None:
        """143 after SIGTERM, 130 after SIGINT or another interrupt, None if neither came."""
        if self.received == signal.SIGTERM:
            return EXIT_SIGTERM
        return EXIT_SIGINT if interrupted else None


class HoldSignals:
    """While the outputs are written, hold a first SIGINT/SIGTERM until they are (a second one
    interrupts, for a write that hangs): a Ctrl-C pressed twice to stop a long plan must not
    throw away its trajectory."""

    def __init__(self) -> None:
        self.received: int | None = None
        self._old: dict[int, Any] = {}

    def __enter__(self) -> "HoldSignals":
        if not _main_thread():
            return self

        def hold(signum: int, frame: Any) -> None:
            if self.received is not None:
                _raise_for(signum)
            self.received = signum

        for s in (signal.SIGINT, signal.SIGTERM):
            self._old[s] = signal.signal(s, hold)
        return self

    def __exit__(self, *exc: object) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old.clear()
