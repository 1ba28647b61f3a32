"""MuJoCo's warnings while planning: collected, not printed.

An unstable step (MuJoCo's "Nan, Inf or huge value in QACC ... The simulation is unstable")
is an outcome the planners handle: the extension diverged, it is infeasible, and
``PlanResult.diverged`` counts it. MuJoCo's own handler writes every such warning to stderr
and appends it to ``MUJOCO_LOG.TXT`` in the working directory: on a model where some controls
blow up (``tests/test_plan.py``'s), a 2-second plan printed 38k warnings (3.6 MB) over the
CLI's progress line and left a 4.5 MB log file behind. While :func:`collect` is active the
warnings go to a handler that counts them by kind instead; on leaving, kinds other than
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


def kind(message: str) -> str:
    """A warning's kind: its text without the simulation time and with numbers as '#'."""
    text = re.sub(r"\s*Time = [-+0-9.eE]+\.?\s*$", "", message.strip())
    return re.sub(r"\d+", "#", text)


_lock = threading.Lock()
_active: list[Collector] = []
_saved: Callable[[str], Any] | None = None


def _dispatch(message: str) -> None:
    with _lock:
        active = list(_active)
    for c in active:
        c.add(message)


@contextmanager
def collect(report: bool = True) -> Iterator[Collector]:
    """Collect MuJoCo's warnings for the duration of the block; with ``report``, warn once
    (:class:`MujocoWarning`) on leaving about kinds other than unstable steps."""
    global _saved
    c = Collector()
    with _lock:
        if not _active:
            _saved = mujoco.get_mju_user_warning()
            mujoco.set_mju_user_warning(_dispatch)
        _active.append(c)
    try:
        yield c
    finally:
        with _lock:
            _active.remove(c)
            if not _active:
                mujoco.set_mju_user_warning(_saved)
                _saved = None
        others = c.others()
        if report and others:
            listed = "; ".join(f"{n} x {k!r}" for k, n in sorted(others.items(), key=lambda kv: -kv[1]))
            warnings.warn(f"MuJoCo warned while planning: {listed}", MujocoWarning, stacklevel=3)
