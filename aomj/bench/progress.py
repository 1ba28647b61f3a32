"""The bench's progress display: runs done of all, failures, elapsed time and ETA, and the runs
in flight with their time, iterations and best cost so far, fed by the runs' progress messages
(:mod:`aomj.bench.worker`).

On a terminal it is a block of lines redrawn in place at most every ``refresh`` seconds (so
every second while runs are in flight, not only when one finishes); elsewhere (a log file, a
pipe) it is one plain line at most every ``every`` seconds, and one when the last run is done.
Runs in flight are listed in the order of the configuration.
"""

from __future__ import annotations

import math
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TextIO

from aomj.bench.config import RunKey
from aomj.bench.worker import Record

__all__ = ["InFlight", "ProgressDisplay", "format_duration"]


def format_duration(s: float) -> str:
    """Seconds as ``42s``, ``3m05s`` or ``1h02m`` (``?`` if unknown)."""
    if not math.isfinite(s):
        return "?"
    s = int(round(s))
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s}s"


def _count(n: int) -> str:
    return f"{n / 1000:.1f}k" if n >= 10_000 else str(n)


@dataclass
class InFlight:
    """A run that has started and not yet finished, as last reported."""

    key: RunKey
    time: float = 0.0
    iteration: int = 0
    nodes: int = 0
    best: float | None = None

    def describe(self) -> str:
        best = f"best {self.best:.5g}" if self.best is not None else "no solution yet"
        return f"{self.time:.1f} s, {_count(self.iteration)} it, {best}"


class ProgressDisplay:
    """Progress of a bench on ``stream`` (None: nothing is shown, the state is still kept).

    Args:
        total: runs in the bench; ``done``: of them, finished before it started (resumed).
        order: the runs' keys in the order of the configuration.
        show_finished: also print one line per finished run (its cost, first solution, iterations).
        max_lines: runs in flight listed on a terminal (the rest are counted).
    """

    def __init__(self, total: int, done: int, stream: TextIO | None, *, order: Sequence[RunKey] = (),
                 every: float = 10.0, refresh: float = 1.0, show_finished: bool = False, max_lines: int = 8,
                 clock: Callable[[], float] = time.monotonic):
        self.total, self.done, self.start_done, self.errors = total, done, done, 0
        self.stream = stream
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self.every, self.refresh, self.show_finished, self.max_lines = every, refresh, show_finished, max_lines
        self.clock = clock
        self.t0 = clock()
        self.last = -math.inf
        self.rank = {k: i for i, k in enumerate(order)}
        self.in_flight: dict[RunKey, InFlight] = {}
        self.finished: set[RunKey] = set()
        self.drawn = 0  # lines of the block on the terminal now
        self.final_shown = False

    # -- state ---------------------------------------------------------------------------------

    def message(self, msg: dict[str, Any]) -> None:
        """A run's progress message (``start`` or ``progress``); then redraw if it is time."""
        try:
            key: RunKey = (str(msg["key"][0]), str(msg["key"][1]), int(msg["key"][2]))
        except (KeyError, IndexError, TypeError, ValueError):
            return
        if key in self.finished:  # a late message of a run that has finished
            return
        run = self.in_flight.setdefault(key, InFlight(key))
        if msg.get("kind") == "progress":
            run.time = float(msg.get("time") or 0.0)
            run.iteration = int(msg.get("iteration") or 0)
            run.nodes = int(msg.get("nodes") or 0)
            best = msg.get("best")
            run.best = float(best) if best is not None else None
        self.tick()

    def record(self, rec: Record) -> None:
        """A run finished (its record is stored)."""
        key: RunKey = (rec["problem"], rec["planner"], int(rec["seed"]))
        self.done += 1
        self.errors += rec.get("error") is not None
        self.in_flight.pop(key, None)
        self.finished.add(key)
        if self.show_finished and self.stream is not None:
            self.note(self.finished_line(rec))
        self.tick(force=True)

    # -- text ----------------------------------------------------------------------------------

    def status(self) -> str:
        el = self.clock() - self.t0
        new = self.done - self.start_done
        eta = el / new * (self.total - self.done) if new else math.inf
        err = f", {self.errors} failed" if self.errors else ""
        return (f"{self.done}/{self.total} runs{err}, elapsed {format_duration(el)}, "
                f"ETA {format_duration(eta) if self.done < self.total else '0s'}")

    def runs(self) -> list[InFlight]:
        """The runs in flight, in the order of the configuration."""
        return sorted(self.in_flight.values(), key=lambda r: (self.rank.get(r.key, len(self.rank)), r.key))

    @staticmethod
    def name(key: RunKey) -> str:
        return f"{key[0]} {key[1]} seed {key[2]}"

    @staticmethod
    def finished_line(rec: Record) -> str:
        who = ProgressDisplay.name((rec["problem"], rec["planner"], int(rec["seed"])))
        if rec.get("error") is not None:
            return f"  {who}: FAILED {rec['error']['type']}: {rec['error']['message']}"
        its = (rec.get("counters") or {}).get("iterations")
        if rec.get("solved"):
            return f"  {who}: cost {rec['cost']:.6g}, first at {rec['time_to_first']:.2f} s, {its} it"
        return f"  {who}: no solution, {its} it"

    def block(self) -> list[str]:
        """The lines of the terminal display."""
        w = 24
        fill = int(w * self.done / max(self.total, 1))
        lines = [f"  bench [{'#' * fill}{'.' * (w - fill)}] {self.status()}"]
        runs = self.runs()
        lines += [f"    {self.name(r.key)}: {r.describe()}" for r in runs[:self.max_lines]]
        if len(runs) > self.max_lines:
            lines.append(f"    ... and {len(runs) - self.max_lines} more in flight")
        return lines

    def line(self) -> str:
        """The plain progress line (not a terminal)."""
        runs = self.runs()
        flying = "; in flight: " + ", ".join(f"{self.name(r.key)} ({r.describe()})" for r in runs) if runs else ""
        return f"aomj bench: {self.status()}{flying}"

    # -- drawing -------------------------------------------------------------------------------

    def _erase(self) -> str:
        if not self.drawn:
            return ""
        return "\r" + (f"\x1b[{self.drawn - 1}A" if self.drawn > 1 else "") + "\x1b[J"

    def _draw(self, lines: list[str]) -> None:
        assert self.stream is not None
        width = max(shutil.get_terminal_size((100, 24)).columns - 1, 20)
        self.stream.write(self._erase() + "\n".join(x[:width] for x in lines))
        self.stream.flush()
        self.drawn = len(lines)

    def note(self, text: str) -> None:
        """A line printed above the display (which is redrawn below it)."""
        if self.stream is None:
            return
        if self.tty:
            self.stream.write(self._erase() + text + "\n")
            self.drawn = 0
            self._draw(self.block())
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def tick(self, force: bool = False) -> None:
        """Redraw if it is time: on a terminal every ``refresh`` seconds (or now, with
        ``force``); elsewhere a line every ``every`` seconds, and one when the last run is done."""
        if self.stream is None:
            return
        now = self.clock()
        if self.tty:
            if force or now - self.last >= self.refresh:
                self.last = now
                self._draw(self.block())
            return
        final = self.done == self.total and not self.final_shown
        if final or now - self.last >= self.every:
            self.final_shown = self.done == self.total
            self.last = now
            self.stream.write(self.line() + "\n")
            self.stream.flush()

    def close(self) -> None:
        """The final state (no runs in flight), and on a terminal the cursor below it."""
        if self.stream is None or not self.tty:
            return
        self.in_flight.clear()
        self._draw(self.block())
        self.stream.write("\n")
        self.stream.flush()
        self.drawn = 0
