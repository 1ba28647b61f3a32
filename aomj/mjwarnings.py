"""MuJoCo's warnings while planning: collected, not printed.

An unstable step (MuJoCo's "Nan, Inf or huge value in QACC ... The simulation is unstable")
is an outcome the planners handle: the extension diverged, it is infeasible, and
``PlanResult.diverged`` counts it. MuJoCo's own handler writes every such warning to stderr
and appends it to ``MUJOCO_LOG.TXT`` in the working directory: on a model where some controls
blow up (``tests/test_plan.py``'s), a 2-second plan printed 38k warnings (3.6 MB) over the
CLI's progress line and left a 4.5 MB log file behind. While :func:`collect` is active the
warnings go to a handler that keeps them, to be counted by kind; on leaving, kinds other than
instability (too many contacts, a full constraint buffer, ...: they can change the physics
the plan relies on) are reported once, as a :class:`MujocoWarning` with their counts.

The handler is process-wide (MuJoCo has one), so it is installed when the first collector
starts and the previous handler is put back when the last one ends; plans running in several
threads at once each see every warning, since a warning cannot be told apart by run.
"""

from __future__ import annotations

import re
import threading
import warnings
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import lru_cache
from typing import Any

import mujoco

#: the part of the message that marks an unstable step (qpos, qvel, qacc or ctrl)
UNSTABLE = "The simulation is unstable"


class MujocoWarning(RuntimeWarning):
    """MuJoCo warned during planning about something other than an unstable step."""


class Collector:
    """Counts MuJoCo's warnings by kind (the message with its numbers and time removed)."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()

    def add(self, message: str) -> None:
        self.counts[kind(message)] += 1

    @property
    def unstable(self) -> int:
        """Warnings about unstable steps (diverged extensions)."""
        return sum(n for k, n in self.counts.items() if UNSTABLE in k)

    def others(self) -> dict[str, int]:
        """Every other kind of warning, with its count."""
        return {k: n for k, n in self.counts.items() if UNSTABLE not in k}


@lru_cache(maxsize=4096)
def kind(message: str) -> str:
    """A warning's kind: its text without the simulation time and with numbers as '#'."""
    text = re.sub(r"\s*Time = [-+0-9.eE]+\.?\s*$", "", message.strip())
    return re.sub(r"\d+", "#", text)


_lock = threading.Lock()
_active: list[Collector] = []
_saved: Callable[[str], Any] | None = None
# MuJoCo calls the handler from inside a step, in C: a Python exception raised there (a Ctrl-C
# that Python delivers at the handler's first bytecode) cannot unwind through MuJoCo, and the
# process aborts ("libc++abi: terminating": 7 of 8 timed SIGINTs on a blowing-up model, with a
# Python function as the handler). So the handler is a C-level list append, which runs no
# bytecode and so never sees a signal, and the messages are counted later, in ordinary code
# (`drain`, after every rollout and when a collector ends).
_log: list[str] = []
_handler = _log.append


def drain() -> None:
    """Count the messages MuJoCo has handed over since the last call into every active collector."""
    if not _log:
        return
    n = len(_log)
    messages = _log[:n]
    del _log[:n]  # appends from rollout threads meanwhile land after them
    with _lock:
        active = list(_active)
    for c in active:
        for m in messages:
            c.add(m)


@contextmanager
def collect(report: bool = True) -> Iterator[Collector]:
    """Collect MuJoCo's warnings for the duration of the block; with ``report``, warn once
    (:class:`MujocoWarning`) on leaving about kinds other than unstable steps."""
    global _saved
    c = Collector()
    with _lock:
        if not _active:
            _saved = mujoco.get_mju_user_warning()
            mujoco.set_mju_user_warning(_handler)
        _active.append(c)
    try:
        yield c
    finally:
        try:
            drain()
        finally:  # put MuJoCo's handler back even if a Ctrl-C lands in the count
            with _lock:
                _active.remove(c)
                if not _active:
                    mujoco.set_mju_user_warning(_saved)
                    _saved = None
                    _log.clear()
        others = c.others()
        if report and others:
            listed = "; ".join(f"{n} x {k!r}" for k, n in sorted(others.items(), key=lambda kv: -kv[1]))
            warnings.warn(f"MuJoCo warned while planning: {listed}", MujocoWarning, stacklevel=3)
