"""One benchmark run, in whatever process or thread executes it: :func:`run_one` plans as a
:class:`RunSpec` says and returns the run's record (a JSON-ready dict).

While it plans, a run reports to its executor through a *channel*: a ``report`` callable that
gets small dict messages (``{"kind": "start", "key", "pid"}`` once, then ``{"kind":
"progress", "key", "time", "iteration", "nodes", "best"}`` at most every
:data:`REPORT_EVERY` seconds), and a ``stop`` event that ends the plan early (the run then
raises KeyboardInterrupt: an incomplete run is not a result). A worker process gets its channel
once, when it starts (:func:`set_process_channel`); a thread gets its own for one call
(:func:`channel`). Reporting is best effort: a message that cannot be delivered is dropped.
"""

from __future__ import annotations

import contextlib
import math
import os
import platform
import socket
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from datetime import datetime, timezone
from typing import Any, Protocol

import numpy as np

from aomj.bench.config import RunSpec

__all__ = ["RECORD_FORMAT", "REPORT_EVERY", "Record", "Report", "channel", "error_record", "jsonable",
           "run_one", "set_process_channel", "versions"]

RECORD_FORMAT = "aomj-bench-run/1"
#: seconds between two progress messages of one run
REPORT_EVERY = 0.5

Record = dict[str, Any]
Report = Callable[[dict[str, Any]], None]


class StopFlag(Protocol):
    def is_set(self) -> bool: ...


_process: dict[str, Any] = {"report": None, "stop": None}
_thread = threading.local()


def set_process_channel(report: Report | None, stop: StopFlag | None = None) -> None:
    """The channel of every run in this process (a worker process's initializer calls this)."""
    _process["report"], _process["stop"] = report, stop


@contextlib.contextmanager
def channel(report: Report | None, stop: StopFlag | None = None) -> Iterator[None]:
    """The channel of the runs this thread makes inside the block."""
    old = getattr(_thread, "channel", None)
    _thread.channel = (report, stop)
    try:
        yield
    finally:
        _thread.channel = old


def _current() -> tuple[Report | None, StopFlag | None]:
    ch = getattr(_thread, "channel", None)
    return ch if ch is not None else (_process["report"], _process["stop"])


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="microseconds")


def jsonable(v: Any) -> Any:
    """JSON-safe copy: non-finite floats become None, numpy scalars/arrays plain Python."""
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def versions() -> dict[str, str]:
    """aomj, mujoco, numpy and Python versions of this process."""
    import mujoco

    import aomj

    return {"aomj": aomj.__version__, "mujoco": mujoco.__version__, "numpy": np.__version__,
            "python": platform.python_version()}


def _base_record(spec: RunSpec) -> Record:
    return {"format": RECORD_FORMAT, "problem": spec.name, "planner": spec.planner, "seed": spec.seed,
            "trial": spec.trial, "problem_arg": spec.problem, "problem_digest": spec.digest, "budget": spec.budget,
            "overrides": dict(spec.overrides), "settings": dict(spec.overrides), "solved": False,
            "cost": None, "time_to_first": None, "history": [], "counters": None, "stop_reason": None,
            "replay": None, "error": None, "hostname": socket.gethostname(), "pid": os.getpid()}


def error_record(spec: RunSpec, exc: BaseException, started: str | None = None) -> Record:
    """The record of a run that raised ``exc`` (type, message and traceback kept)."""
    rec = _base_record(spec)
    rec["error"] = {"type": type(exc).__name__, "message": str(exc),
                    "traceback": "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))}
    rec["started"] = started or _now()
    rec["ended"] = _now()
    try:
        rec["versions"] = versions()
    except Exception:  # pragma: no cover - only when the environment itself is broken
        rec["versions"] = None
    return rec


class _Reporter:
    """A planner listener that sends the run's progress down its channel, at most every
    :data:`REPORT_EVERY` seconds; a failing channel is dropped, never the run."""

    def __init__(self, report: Report, key: list[Any]):
        self.report: Report | None = report
        self.key = key
        self.last = -math.inf

    def send(self, msg: dict[str, Any]) -> None:
        if self.report is None:
            return
        try:
            self.report({**msg, "key": self.key})
        except Exception:
            self.report = None

    def __call__(self, ev: Any) -> None:
        from aomj.events import Progress

        if isinstance(ev, Progress) and self.report is not None:
            now = time.monotonic()
            if now - self.last >= REPORT_EVERY:
                self.last = now
                self.send({"kind": "progress", "time": float(ev.time), "iteration": int(ev.iteration),
                           "nodes": int(ev.nodes), "best": float(ev.best) if math.isfinite(ev.best) else None})


COUNTERS = ("iterations", "nodes", "pruned", "rollout_steps", "extensions", "feasible", "collided",
            "out_of_bounds", "diverged", "truncated", "physics_time", "propagate_time", "wall_time")


def run_one(spec: RunSpec) -> Record:
    """Plan once as ``spec`` says and return the run's record (never raises on a planner error:
    the record carries it). The best trajectory travels back under ``"trajectory"``.

    Raises KeyboardInterrupt if the run was interrupted (an incomplete run is not a result).
    """
    import aomj
    from aomj.events import Progress

    started = _now()
    report, stop = _current()
    reporter = _Reporter(report, list(spec.key)) if report is not None else None
    if reporter is not None:
        reporter.send({"kind": "start", "pid": os.getpid(), "host": socket.gethostname()})
    try:
        problem = aomj.load_problem(spec.problem)
        trace: list[list[float]] = []
        listeners: list[Callable[[Any], None]] = []
        if reporter is not None:
            listeners.append(reporter)
        if spec.trace:
            def on_event(ev: Any) -> None:
                if isinstance(ev, Progress):
                    trace.append([ev.time, ev.iteration, ev.nodes, ev.best])
            listeners.append(on_event)
        res = aomj.plan(problem, spec.planner, time_limit=spec.time_limit, iterations=spec.iterations,
                        seed=spec.seed, settings=dict(spec.overrides), listeners=listeners, nthread=1,
                        stop=stop.is_set if stop is not None else None)
        if res.stop_reason == "interrupted":
            raise KeyboardInterrupt()
        rec = _base_record(spec)
        rec.update(
            settings=jsonable(res.settings), solved=bool(res.solved),
            cost=float(res.cost) if res.solved else None, time_to_first=res.time_to_first,
            history=[[float(t), int(i), float(c)] for t, i, c in res.history],
            counters={k: getattr(res, k) for k in COUNTERS},
            stop_reason=res.stop_reason)
        if spec.trace:
            rec["trace"] = trace
        if res.trajectory is not None:
            rec["replay"] = aomj.replay(problem, res.trajectory).report()
            rec["trajectory"] = res.trajectory.to_json()
        rec["versions"] = versions()
        rec["started"], rec["ended"] = started, _now()
        return jsonable(rec)  # type: ignore[no-any-return]
    except Exception as e:
        return jsonable(error_record(spec, e, started))  # type: ignore[no-any-return]
