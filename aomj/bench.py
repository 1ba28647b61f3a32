"""``aomj bench``: seeded benchmark runs of planners on problems, a summary table and figures.

Each run (problem, planner, seed) is one :func:`aomj.plan` call in a worker (a local process,
a Dask worker, or this process with ``workers=0``) with ``nthread=1``. Its record (one JSON
line in ``OUT/runs.jsonl``) holds the settings, the outcome, the improvement history, the final
counters, a replay check of the best trajectory, versions, host and timestamps. Records are
appended as runs finish (one write, flush, fsync), so an interrupted benchmark loses only the
runs in flight, and rerunning the same command resumes: finished runs are skipped, runs that
raised are retried, and a partly written last line is cut off. ``OUT/summary.csv`` and one
figure per problem (``OUT/<problem>.png``) are rewritten atomically at the end.

Python use::

    from aomj.bench import BenchConfig, run_bench
    out = run_bench(BenchConfig(["kink"], ["ao-rrt", "ao-est"], trials=3, time_limit=5.0), "out/b")
    print(out.rows)            # the summary rows, as written to summary.csv

Statistics: the cost of a run at a checkpoint (10%, 25%, 50%, 100% of the budget, on the
budget's axis: seconds for a time budget, iterations for an iteration-only budget) is its best
cost by then. Runs without a solution by then count in the success rate and are left out of the
cost statistics (the ``cost_stats_over`` column says so). Runs that raised are counted in
``errors`` and left out of everything else.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import math
import multiprocessing
import os
import platform
import signal
import socket
import sys
import time
import traceback
import uuid
from collections.abc import Callable, Generator, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from aomj.errors import AomjError, PlannerError, SettingsError
from aomj.exitcodes import EXIT_FAILED, EXIT_OK, EXIT_SIGINT, EXIT_SIGTERM
from aomj.fileio import atomic_write_bytes, atomic_write_text
from aomj.signals import Signals

RECORD_FORMAT = "aomj-bench-run/1"
CHECKPOINTS = (0.10, 0.25, 0.50, 1.00)
EXIT_RUN_ERRORS = EXIT_FAILED

Record = dict[str, Any]
Runner = Callable[["RunSpec"], Record]


# --------------------------------------------------------------------------------------------
# configuration and validation


@dataclass(frozen=True)
class RunSpec:
    """One benchmark run: everything a worker needs (picklable, no loaded objects).

    ``problem`` is what :func:`aomj.load_problem` gets (bundled name or spec path); ``name`` the
    loaded problem's name, which keys the record. ``trace`` adds periodic progress samples
    ``[seconds, iteration, nodes, best]`` to the record (for time-per-iteration plots).
    """

    problem: str
    name: str
    planner: str
    seed: int
    trial: int
    time_limit: float | None
    iterations: int | None
    overrides: tuple[tuple[str, str], ...] = ()
    trace: bool = False
    #: the loaded problem's digest (spec, model, named functions): a resumed bench refuses to mix
    #: runs of an edited problem with the earlier ones
    digest: str = ""

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.name, self.planner, self.seed)

    @property
    def budget(self) -> dict[str, Any]:
        return {"time_limit": self.time_limit, "iterations": self.iterations}


@dataclass
class BenchConfig:
    """What to run: every problem x planner x trial, seeds ``seed_base + trial``.

    ``settings`` maps a planner name to its setting overrides (values may be strings, parsed
    strictly); the key ``"*"`` applies to every planner. At least one of ``time_limit``
    (seconds) and ``iterations`` is required.
    """

    problems: Sequence[str]
    planners: Sequence[str]
    trials: int = 10
    time_limit: float | None = None
    iterations: int | None = None
    seed_base: int = 0
    settings: dict[str, dict[str, Any]] = field(default_factory=dict)
    trace: bool = False


@dataclass
class ProblemInfo:
    """What the summary and figures need to know about a problem."""

    name: str
    cost: str


def _dedupe(items: Iterable[str]) -> list[str]:
    out: list[str] = []
    for it in items:
        if it not in out:
            out.append(it)
    return out


def validate(config: BenchConfig) -> tuple[list[RunSpec], dict[str, ProblemInfo]]:
    """Check names, settings and budget before anything runs; the run list in order.

    Raises :class:`AomjError` subclasses naming the valid problems, planners or settings.
    """
    import aomj

    problems = _dedupe(p.strip() for p in config.problems if p.strip())
    planners = _dedupe(p.strip() for p in config.planners if p.strip())
    if not problems:
        raise AomjError(f"no problems given; valid: {', '.join(aomj.bundled_problems())}")
    if not planners:
        raise PlannerError(f"no planners given; valid: {', '.join(p.name for p in aomj.planners())}")
    if isinstance(config.trials, bool) or not isinstance(config.trials, int) or config.trials < 1:
        raise AomjError(f"trials must be a positive integer, got {config.trials!r}")
    if isinstance(config.seed_base, bool) or not isinstance(config.seed_base, int) or config.seed_base < 0:
        raise AomjError(f"seed base must be a non-negative integer, got {config.seed_base!r}")
    if config.time_limit is None and config.iterations is None:
        raise PlannerError("give a budget per run: --time SECONDS and/or --iterations N")
    if config.time_limit is not None and (isinstance(config.time_limit, bool)
                                          or not isinstance(config.time_limit, (int, float))
                                          or not math.isfinite(config.time_limit) or config.time_limit <= 0):
        raise PlannerError(f"time limit must be a positive number of seconds, got {config.time_limit!r}")
    if config.iterations is not None and (isinstance(config.iterations, bool)
                                          or not isinstance(config.iterations, int) or config.iterations <= 0):
        raise PlannerError(f"iterations must be a positive integer, got {config.iterations!r}")
    loaded: dict[str, tuple[str, aomj.Problem]] = {}  # by problem name: (the argument, the problem)
    for arg in problems:
        p = aomj.load_problem(arg)  # UnknownNameError lists the bundled problems
        if p.name in loaded:
            raise AomjError(f"two problems named {p.name!r} ({loaded[p.name][0]!r} and {arg!r})")
        loaded[p.name] = (arg, p)
    infos = {pn: ProblemInfo(pn, p.cost.description) for pn, (_, p) in loaded.items()}
    from aomj.settings import make_settings

    unknown = sorted(set(config.settings) - set(planners) - {"*"})
    if unknown:
        raise SettingsError(f"--set for planner {unknown[0]!r}, which is not benchmarked; "
                            f"benchmarked: {', '.join(planners)}")
    overrides: dict[str, tuple[tuple[str, str], ...]] = {}
    for pl in planners:
        info = aomj.get_planner(pl)  # PlannerError lists the registered planners
        ov = {**config.settings.get("*", {}), **config.settings.get(pl, {})}
        try:
            make_settings(info.settings, ov)
        except SettingsError as e:
            raise SettingsError(f"planner {pl!r}: {e}") from None
        overrides[pl] = tuple(sorted((k, str(v)) for k, v in ov.items()))
    tl = None if config.time_limit is None else float(config.time_limit)
    specs = [RunSpec(arg, pn, pl, config.seed_base + t, t, tl, config.iterations, overrides[pl],
                     config.trace, p.digest)
             for pn, (arg, p) in loaded.items() for pl in planners for t in range(config.trials)]
    return specs, infos


# --------------------------------------------------------------------------------------------
# one run (in a worker)


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="microseconds")


def _finite(v: Any) -> Any:
    """JSON-safe copy: non-finite floats become None, numpy scalars/arrays plain Python."""
    if isinstance(v, dict):
        return {str(k): _finite(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite(x) for x in v]
    if isinstance(v, np.ndarray):
        return _finite(v.tolist())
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


def run_one(spec: RunSpec) -> Record:
    """Plan once as ``spec`` says and return the run's record (never raises on a planner error:
    the record carries it). The best trajectory travels back under ``"trajectory"``.

    Raises KeyboardInterrupt if the run was interrupted (an incomplete run is not a result).
    """
    import aomj
    from aomj.events import Progress

    started = _now()
    try:
        problem = aomj.load_problem(spec.problem)
        trace: list[list[float]] = []
        listeners = []
        if spec.trace:
            def on_event(ev: Any) -> None:
                if isinstance(ev, Progress):
                    trace.append([ev.time, ev.iteration, ev.nodes, ev.best])
            listeners.append(on_event)
        res = aomj.plan(problem, spec.planner, time_limit=spec.time_limit, iterations=spec.iterations,
                        seed=spec.seed, settings=dict(spec.overrides), listeners=listeners, nthread=1)
        if res.stop_reason == "interrupted":
            raise KeyboardInterrupt()
        rec = _base_record(spec)
        rec.update(
            settings=_finite(res.settings), solved=bool(res.solved),
            cost=float(res.cost) if res.solved else None, time_to_first=res.time_to_first,
            history=[[float(t), int(i), float(c)] for t, i, c in res.history],
            counters={"iterations": res.iterations, "nodes": res.nodes, "pruned": res.pruned,
                      "rollout_steps": res.rollout_steps, "extensions": res.extensions,
                      "feasible": res.feasible, "physics_time": res.physics_time,
                      "propagate_time": res.propagate_time, "wall_time": res.wall_time},
            stop_reason=res.stop_reason)
        if spec.trace:
            rec["trace"] = trace
        if res.trajectory is not None:
            rec["replay"] = aomj.replay(problem, res.trajectory).report()
            rec["trajectory"] = res.trajectory.to_json()
        rec["versions"] = versions()
        rec["started"], rec["ended"] = started, _now()
        return _finite(rec)
    except Exception as e:
        return _finite(error_record(spec, e, started))


def _worker_init() -> None:
    """Local worker processes ignore Ctrl-C: the parent decides, and stops them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# --------------------------------------------------------------------------------------------
# executors: each yields records as runs finish, and stops its workers when closed early


def execute_inline(specs: Sequence[RunSpec], runner: Runner | None = None) -> Generator[Record, None, None]:
    """Run in this process, one after another (``workers=0``: debugging, tests)."""
    run = runner or run_one
    for s in specs:
        yield run(s)


def _mp_context() -> Any:
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def execute_local(specs: Sequence[RunSpec], workers: int, runner: Runner | None = None) -> Generator[Record, None, None]:
    """Run over ``workers`` local processes (forkserver, or spawn where there is none)."""
    if not specs:
        return
    run = runner or run_one
    ex = ProcessPoolExecutor(max_workers=max(1, min(workers, len(specs))), mp_context=_mp_context(),
                             initializer=_worker_init)
    finished = False
    try:
        futures = {ex.submit(run, s): s for s in specs}
        for f in as_completed(futures):
            try:
                rec = f.result()
            except Exception as e:  # the worker died (BrokenProcessPool) or the record would not pickle
                rec = error_record(futures[f], e)
            yield rec
        finished = True
    finally:
        if not finished:
            for p in list(getattr(ex, "_processes", {}).values()):  # our own workers, by process
                if p.is_alive():
                    p.terminate()
        ex.shutdown(wait=finished, cancel_futures=True)


def dask_client(scheduler: Any) -> tuple[Any, bool]:
    """A ``distributed.Client`` for ``scheduler`` (address or client); (client, we_own_it)."""
    try:
        import distributed
    except ImportError:
        raise AomjError("--scheduler needs dask.distributed: pip install aomj[cluster]") from None
    if isinstance(scheduler, distributed.Client):
        return scheduler, False
    try:
        return distributed.Client(scheduler, timeout="20s"), True
    except (OSError, TimeoutError, ValueError) as e:
        raise AomjError(f"cannot connect to the Dask scheduler at {scheduler!r}: {e}") from None


def execute_dask(specs: Sequence[RunSpec], client: Any, runner: Runner | None = None) -> Generator[Record, None, None]:
    """Run on a Dask distributed cluster (the workers need aomj installed)."""
    import distributed

    if not specs:
        return
    run = runner or run_one
    futures = {}
    for s in specs:
        key = f"aomj-bench-{s.name}-{s.planner}-{s.seed}-{uuid.uuid4().hex[:10]}"
        futures[client.submit(run, s, key=key, pure=False, retries=0)] = s
    finished = False
    try:
        for f in distributed.as_completed(list(futures)):
            try:
                rec = f.result()
            except Exception as e:  # the worker died or the task was lost
                rec = error_record(futures[f], e)
            yield rec
        finished = True
    finally:
        if not finished:
            client.cancel(list(futures))


# --------------------------------------------------------------------------------------------
# the record log: append-only JSON lines, repaired on open


def _key(rec: Record) -> tuple[str, str, int]:
    return (rec["problem"], rec["planner"], int(rec["seed"]))


class RunLog:
    """``runs.jsonl``: one complete JSON record per line, appended durably."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def read(self, repair: bool = False, warn: TextIO | None = None) -> list[Record]:
        """Every complete record in file order.

        A last line without its newline was cut off mid-write (records are written with one
        ``write`` ending in a newline): it is skipped, and with ``repair`` cut off the file. So is
        a garbled last line. A garbled line before the last is damage this does not guess about:
        AomjError.
        """
        if not self.path.exists():
            return []
        data = self.path.read_bytes()
        cut = data.rfind(b"\n") + 1  # end of the last complete line
        lines = data[:cut].split(b"\n")[:-1]
        records: list[Record] = []
        pos = 0
        for n, line in enumerate(lines):
            if line.strip():
                try:
                    rec = json.loads(line)
                    if not isinstance(rec, dict) or rec.get("format") != RECORD_FORMAT:
                        raise ValueError("not a record")
                except ValueError:
                    if n < len(lines) - 1:
                        raise AomjError(f"{self.path}:{n + 1}: not a benchmark record; the file is damaged "
                                        f"(fix or remove that line, or use a new --out)") from None
                    cut = pos
                    break
                records.append(rec)
            pos += len(line) + 1
        if cut < len(data):
            if warn is not None:
                warn.write(f"aomj bench: {self.path}: ignoring an incomplete last line ({len(data) - cut} bytes)"
                           f"{'; cut off' if repair else ''}\n")
            if repair:
                with open(self.path, "r+b") as f:
                    f.truncate(cut)
                    f.flush()
                    os.fsync(f.fileno())
        return records

    def append(self, rec: Record) -> None:
        """Append ``rec`` as one line with a single write, then flush and fsync."""
        line = (json.dumps(rec, allow_nan=False, separators=(",", ":")) + "\n").encode()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            view = memoryview(line)
            while view:
                n = os.write(fd, view)
                view = view[n:]
            os.fsync(fd)
        finally:
            os.close(fd)


def latest(records: Iterable[Record]) -> dict[tuple[str, str, int], Record]:
    """The last record of each (problem, planner, seed), except that a later error does not
    replace an earlier finished run."""
    out: dict[tuple[str, str, int], Record] = {}
    for r in records:
        k = _key(r)
        if k in out and out[k].get("error") is None and r.get("error") is not None:
            continue
        out[k] = r
    return out


def load_records(out: str | Path) -> list[Record]:
    """The current record of every run in a bench directory (see :func:`latest`)."""
    return list(latest(RunLog(Path(out) / "runs.jsonl").read()).values())


# --------------------------------------------------------------------------------------------
# statistics


def budget_axis(budget: dict[str, Any]) -> tuple[str, float]:
    """("time", seconds) for a time budget, else ("iterations", n)."""
    if budget.get("time_limit") is not None:
        return "time", float(budget["time_limit"])
    return "iterations", float(budget["iterations"])


def cost_at(rec: Record, x: float, axis: str) -> float:
    """A run's best cost by ``x`` seconds (axis "time") or iterations; inf before its first."""
    col = 0 if axis == "time" else 1
    c = math.inf
    for h in rec.get("history") or []:
        if h[col] <= x:
            c = min(c, h[2])
    return c


def final_cost(rec: Record) -> float:
    return float(rec["cost"]) if rec.get("solved") and rec.get("cost") is not None else math.inf


def cost_matrix(recs: Sequence[Record], grid: np.ndarray, axis: str) -> np.ndarray:
    """(runs, len(grid)) best cost of each run at each grid point (inf before its first)."""
    col = 0 if axis == "time" else 1
    out = np.full((len(recs), len(grid)), np.inf)
    for i, r in enumerate(recs):
        for h in r.get("history") or []:
            out[i, grid >= h[col]] = np.minimum(out[i, grid >= h[col]], h[2])
    return out


def _stats(v: Sequence[float]) -> tuple[float, float, float]:
    a = np.asarray(v, float)
    if len(a) == 0:
        return math.nan, math.nan, math.nan
    return float(np.median(a)), float(np.mean(a)), float(np.std(a, ddof=1)) if len(a) > 1 else math.nan


def _pct(f: float) -> str:
    return f"{round(f * 100):d}"


def summary_columns() -> list[str]:
    cols = ["problem", "planner", "runs", "errors", "success_rate", "budget_axis", "budget",
            "cost_stats_over"]
    for f in CHECKPOINTS:
        p = _pct(f)
        cols += [f"at_{p}", f"solved_{p}", f"success_{p}", f"median_cost_{p}", f"mean_cost_{p}",
                 f"std_cost_{p}"]
    cols += ["median_time_to_first", "median_iterations_to_first", "mean_iterations", "mean_wall_time",
             "replay_verified"]
    return cols


def summarize(records: Iterable[Record]) -> list[dict[str, Any]]:
    """One row per (problem, planner), in first-seen order: see the module docstring."""
    groups: dict[tuple[str, str], list[Record]] = {}
    for r in records:
        groups.setdefault((r["problem"], r["planner"]), []).append(r)
    rows = []
    for (prob, pl), recs in groups.items():
        ok = [r for r in recs if r.get("error") is None]
        errors = len(recs) - len(ok)
        budget = (ok or recs)[0]["budget"]
        axis, b = budget_axis(budget)
        n = len(ok)
        row: dict[str, Any] = {"problem": prob, "planner": pl, "runs": n, "errors": errors,
                               "success_rate": (sum(bool(r["solved"]) for r in ok) / n) if n else math.nan,
                               "budget_axis": axis, "budget": b,
                               "cost_stats_over": "solved runs only (unsolved excluded, counted in success)"}
        for f in CHECKPOINTS:
            p = _pct(f)
            costs = [final_cost(r) if f == 1.0 else cost_at(r, f * b, axis) for r in ok]
            solved = [c for c in costs if math.isfinite(c)]
            med, mean, std = _stats(solved)
            row.update({f"at_{p}": f * b, f"solved_{p}": len(solved),
                        f"success_{p}": len(solved) / n if n else math.nan,
                        f"median_cost_{p}": med, f"mean_cost_{p}": mean, f"std_cost_{p}": std})
        firsts = [r for r in ok if r.get("solved") and r.get("history")]
        row["median_time_to_first"] = _stats([r["time_to_first"] if r.get("time_to_first") is not None
                                              else r["history"][0][0] for r in firsts])[0]
        row["median_iterations_to_first"] = _stats([r["history"][0][1] for r in firsts])[0]
        row["mean_iterations"] = _stats([r["counters"]["iterations"] for r in ok])[1]
        row["mean_wall_time"] = _stats([r["counters"]["wall_time"] for r in ok])[1]
        row["replay_verified"] = f"{sum(_verified(r) for r in ok if r.get('solved'))}/{sum(bool(r.get('solved')) for r in ok)}"
        rows.append(row)
    return rows


def _verified(r: Record) -> bool:
    """A solved run's replay through plain mj_step reached the goal, touched no obstacle and
    cost what the planner said (1e-6 relative)."""
    from aomj.trajectory import report_verified

    rep = r.get("replay")
    return isinstance(rep, dict) and bool(rep) and report_verified(rep)


def _csv_value(v: Any) -> Any:
    if isinstance(v, float):
        return "" if not math.isfinite(v) else repr(v)
    return v


def write_summary_csv(rows: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """Write the summary rows as CSV, atomically (undefined statistics are empty cells)."""

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=summary_columns(), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: _csv_value(v) for k, v in r.items()})
    return atomic_write_text(path, buf.getvalue())


# --------------------------------------------------------------------------------------------
# figures


def require_matplotlib() -> Any:
    """matplotlib.pyplot with the Agg backend, or AomjError saying how to install it."""
    try:
        import matplotlib
    except ImportError:
        raise AomjError("figures need matplotlib: pip install aomj[bench] (or pass --no-plot)") from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: str | Path, dpi: int = 110) -> Path:
    """Save a matplotlib figure as PNG, atomically, and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def time_grid(axis: str, budget: float, log: bool, recs: Sequence[Record] = (), n: int = 200) -> np.ndarray:
    """Sample points on the budget axis: linear over (0, budget], or log-spaced from just
    before the earliest improvement."""
    if log:
        col = 0 if axis == "time" else 1
        firsts = [h[col] for r in recs for h in (r.get("history") or [])[:1] if h[col] > 0]
        lo = min(firsts) * 0.8 if firsts else budget / 1000
        lo = min(max(lo, budget / 1e5), budget / 10)
        return np.geomspace(lo, budget, n)
    return np.linspace(0, budget, n + 1)[1:]


def plot_curves(ax: Any, ax_frac: Any, recs: Sequence[Record], grid: np.ndarray, axis: str, label: str,
                color: Any = None, min_solved: float = 0.5, band_alpha: float = 0.18) -> None:
    """Mean best cost over the solved runs with a ±1 std band: solid where at least
    ``min_solved`` of the runs have a solution, dotted (no band) where fewer do; the solved
    fraction on ``ax_frac`` (if given)."""
    m = cost_matrix(recs, grid, axis)
    fin = np.isfinite(m)
    frac = fin.mean(axis=0) if len(recs) else np.zeros(len(grid))
    cnt = fin.sum(axis=0)
    vals = np.where(fin, m, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = vals.sum(axis=0) / cnt
        var = (np.where(fin, (m - mean) ** 2, 0.0)).sum(axis=0) / np.maximum(cnt - 1, 1)
    std = np.sqrt(var)
    show = frac >= min_solved
    some = (cnt > 0) & ~show
    # the dotted part runs up to the first solid point so the line has no gap
    some_ext = some | (show & np.concatenate([[False], some[:-1]]))
    (line,) = ax.plot(grid, np.where(show, mean, np.nan), label=label, color=color, lw=1.8)
    ax.plot(grid, np.where(some_ext, mean, np.nan), color=line.get_color(), lw=1.0, ls=":")
    ax.fill_between(grid, np.where(show, mean - std, np.nan), np.where(show, mean + std, np.nan),
                    color=line.get_color(), alpha=band_alpha, lw=0)
    if ax_frac is not None:
        ax_frac.plot(grid, frac, color=line.get_color(), lw=1.5, label=label)


def plain_log_ticks(ax: Any) -> None:
    """Label a log x axis 0.1, 0.2, 0.5, 1, 2, ... (no crowded minor labels)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    ax.xaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())


def plot_problem(records: Sequence[Record], problem: str, path: str | Path, *, cost_label: str | None = None,
                 log_time: bool = False, title: str | None = None, planner_order: Sequence[str] = ()) -> Path:
    """The paper's benchmark figure for one problem: mean best cost vs time per planner, ±1 std
    band over the solved runs, solid where at least half the runs have a solution (dotted where
    fewer do); below it the fraction of runs solved. Planners are drawn (and coloured) in
    ``planner_order``, then in the order of the records."""
    plt = require_matplotlib()
    recs = [r for r in records if r["problem"] == problem and r.get("error") is None]
    by_pl: dict[str, list[Record]] = {}
    for r in recs:
        by_pl.setdefault(r["planner"], []).append(r)
    if not recs:
        raise AomjError(f"no finished runs of {problem!r} to plot")
    axis, b = budget_axis(recs[0]["budget"])
    grid = time_grid(axis, b, log_time, recs)
    fig, (ax, axf) = plt.subplots(2, 1, figsize=(7.2, 5.6), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1], "hspace": 0.08})
    colors = plt.get_cmap("tab10")
    order = _dedupe([*planner_order, *by_pl])
    for i, pl in enumerate(order):
        rs = by_pl.get(pl)
        if rs:
            plot_curves(ax, axf, rs, grid, axis, f"{pl} ({sum(bool(r['solved']) for r in rs)}/{len(rs)} solved)",
                        colors(i % 10))
    n = max(len(rs) for rs in by_pl.values())
    ax.set_title(title or f"{problem}: best cost vs {'time' if axis == 'time' else 'iterations'} "
                          f"(mean of {n} runs; band ±1 std)")
    ax.set_ylabel(f"cost [{cost_label or 'cost'}]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    axf.set_ylabel("solved\nfraction")
    axf.set_ylim(-0.05, 1.05)
    axf.grid(True, alpha=0.3)
    axf.set_xlabel("time [s]" if axis == "time" else "iterations")
    if log_time:
        axf.set_xscale("log")
        plain_log_ticks(axf)
    axf.set_xlim(grid[0], grid[-1])
    ax.text(0.01, 0.02, "mean over solved runs: solid where at least half the runs have a solution, "
                        "dotted where fewer", transform=ax.transAxes,
            fontsize=7, color="0.4")
    return save_figure(fig, path)


# --------------------------------------------------------------------------------------------
# progress and the run loop


def _fmt_s(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    s = int(round(s))
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s}s"


class Progress:
    """done/total and ETA on ``stream``: a bar redrawn in place on a terminal, otherwise a plain
    line at most every ``every`` seconds (and at the end)."""

    def __init__(self, total: int, already: int, stream: TextIO | None, every: float = 10.0):
        self.total, self.done, self.errors = total, already, 0
        self.start_done = already
        self.stream = stream
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self.every = every
        self.t0 = time.monotonic()
        self.last = -math.inf

    def line(self) -> str:
        el = time.monotonic() - self.t0
        new = self.done - self.start_done
        eta = el / new * (self.total - self.done) if new else math.inf
        err = f", {self.errors} failed" if self.errors else ""
        return f"{self.done}/{self.total} runs{err}, elapsed {_fmt_s(el)}, ETA {_fmt_s(eta) if self.done < self.total else '0s'}"

    def update(self, rec: Record | None = None) -> None:
        if rec is not None:
            self.done += 1
            self.errors += rec.get("error") is not None
        if self.stream is None:
            return
        if self.tty:
            w = 24
            fill = int(w * self.done / max(self.total, 1))
            self.stream.write(f"\r  bench [{'#' * fill}{'.' * (w - fill)}] {self.line()}   ")
            self.stream.flush()
            return
        now = time.monotonic()
        if rec is None or now - self.last >= self.every or self.done == self.total:
            self.last = now
            self.stream.write(f"aomj bench: {self.line()}\n")
            self.stream.flush()

    def close(self) -> None:
        if self.stream is not None and self.tty:
            self.stream.write("\n")
            self.stream.flush()


@dataclass
class BenchOutcome:
    """What :func:`run_bench` did: the records of the requested runs, the summary rows of the
    whole directory, the runs that raised, and where things were written."""

    out: Path
    records: list[Record]
    rows: list[dict[str, Any]]
    errors: list[Record]
    ran: int
    skipped: int
    total: int
    interrupted: bool
    signal: int | None
    figures: list[Path]
    summary: Path | None

    @property
    def exit_code(self) -> int:
        if self.signal == signal.SIGTERM:
            return EXIT_SIGTERM
        if self.interrupted:
            return EXIT_SIGINT
        return EXIT_RUN_ERRORS if self.errors else EXIT_OK


def _check_compatible(existing: Iterable[Record], specs: Sequence[RunSpec], path: Path) -> None:
    want = {(s.name, s.planner): s for s in specs}
    for r in existing:
        s = want.get((r["problem"], r["planner"]))
        if s is None:
            continue
        if r.get("problem_digest") and s.digest and r["problem_digest"] != s.digest:
            raise AomjError(
                f"{path} already has {r['problem']}/{r['planner']} runs of another version of that problem (its "
                f"spec, model or the functions it names changed since): use a new --out")
        if r.get("budget") != s.budget or r.get("overrides", {}) != dict(s.overrides):
            raise AomjError(
                f"{path} already has {r['problem']}/{r['planner']} runs with budget {r.get('budget')} and "
                f"settings {r.get('overrides')}, not {s.budget} and {dict(s.overrides)}: rerun with those, "
                f"or use a new --out")


def _store(out: Path, log: RunLog, rec: Record) -> None:
    traj = rec.pop("trajectory", None)
    if traj is not None:
        rel = Path("trajectories") / rec["problem"] / f"{rec['planner'].replace('*', 'star')}-seed{rec['seed']}.json"
        atomic_write_text(out / rel, json.dumps(traj, indent=1) + "\n")
        rec["trajectory_file"] = str(rel)
    log.append(rec)


def run_bench(config: BenchConfig, out: str | Path, *, workers: int | None = None, scheduler: Any = None,
              plot: bool = True, log_time: bool = False, progress: TextIO | None = sys.stderr,
              runner: Runner | None = None, planner_order: Sequence[str] = ()) -> BenchOutcome:
    """Run (or resume) a benchmark into ``out``; see the module docstring.

    Args:
        workers: local worker processes (default: ``os.cpu_count()``; 0 = in this process).
        scheduler: a Dask scheduler address (``tcp://host:port``) or ``distributed.Client``;
            when given, runs go to the cluster and ``workers`` is ignored.
        plot: write ``<problem>.png`` for each problem of ``config`` (needs matplotlib), with
            every planner ``out`` has runs of (colours in ``planner_order``, then config order).
        progress: where the progress bar / lines go (None: nowhere).
        runner: replaces :func:`run_one` (must be picklable for worker processes).
    """
    specs, infos = validate(config)
    if plot:
        require_matplotlib()
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise AomjError(f"workers must be a non-negative integer, got {workers!r}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise AomjError(f"--out {out} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    log = RunLog(out / "runs.jsonl")
    existing = log.read(repair=True, warn=progress)
    _check_compatible(existing, specs, log.path)
    done = {k for k, r in latest(existing).items() if r.get("error") is None}
    todo = [s for s in specs if s.key not in done]
    client, own_client = (dask_client(scheduler) if scheduler is not None and todo else (None, False))
    bar = Progress(len(specs), len(specs) - len(todo), progress)
    if progress is not None and len(todo) < len(specs):
        progress.write(f"aomj bench: resuming in {out}: {len(specs) - len(todo)} of {len(specs)} runs "
                       f"already done\n")
    interrupted = False
    ran = 0
    with Signals() as sig:
        try:
            if client is not None:
                gen = execute_dask(todo, client, runner)
            elif workers == 0:
                gen = execute_inline(todo, runner)
            else:
                gen = execute_local(todo, workers, runner)
            with contextlib.closing(gen):
                bar.update()
                for rec in gen:
                    _store(out, log, rec)
                    ran += 1
                    bar.update(rec)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            bar.close()
            if own_client and client is not None:
                with contextlib.suppress(Exception):
                    client.close()
    all_records = list(latest(log.read()).values())
    keys = {s.key for s in specs}
    mine = [r for r in all_records if _key(r) in keys]
    rows = summarize(all_records)
    summary = write_summary_csv(rows, out / "summary.csv") if rows else None
    figures = []
    if plot:
        for prob, info in infos.items():
            if any(r["problem"] == prob and r.get("error") is None for r in all_records):
                figures.append(plot_problem(all_records, prob, out / f"{prob}.png", cost_label=info.cost,
                                            log_time=log_time, planner_order=[*planner_order, *(p.strip() for p in config.planners)]))
    errors = [r for r in mine if r.get("error") is not None]
    return BenchOutcome(out, mine, rows, errors, ran, len(specs) - len(todo), len(specs), interrupted,
                        sig.received, figures, summary)


# --------------------------------------------------------------------------------------------
# the CLI


def _fmt_cost(v: Any) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.4g}"


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """The terminal table: problem, planner, success, median cost at 100%, median time to first."""
    head = ("problem", "planner", "success", "median cost", "median first")
    body = []
    for r in rows:
        n = r["runs"]
        s = f"{r['solved_100']}/{n}" + (f" ({r['errors']} failed)" if r["errors"] else "")
        first = r["median_time_to_first"]
        body.append((r["problem"], r["planner"], s, _fmt_cost(r["median_cost_100"]),
                     "-" if not math.isfinite(first) else f"{first:.2f} s"))
    w = [max(len(x[i]) for x in [head, *body]) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w[i]) if i < 2 else c.rjust(w[i]) for i, c in enumerate(row))
             for row in [head, *body]]
    return "\n".join(lines)


def parse_sets(items: Sequence[str], planners: Sequence[str]) -> dict[str, dict[str, str]]:
    """``planner:name=value`` (one planner) or ``name=value`` (every planner) into overrides."""
    out: dict[str, dict[str, str]] = {}
    for it in items:
        lhs, sep, value = it.partition("=")
        if not sep or not lhs.strip():
            raise SettingsError(f"--set expects planner:name=value (or name=value for every planner), got {it!r}")
        pl, colon, name = lhs.rpartition(":")
        pl = pl.strip() if colon else "*"
        if colon and pl not in planners:
            raise SettingsError(f"--set {it!r}: planner {pl!r} is not benchmarked; benchmarked: {', '.join(planners)}")
        out.setdefault(pl, {})[name.strip()] = value.strip()
    return out


def _names(s: str) -> list[str]:
    return [x.strip() for x in s.split(",") if x.strip()]


def run_cli(args: argparse.Namespace) -> int:
    """``aomj bench``: run, then print the table and any failed runs; the exit status."""
    planners = _names(args.planners)
    config = BenchConfig(_names(args.problems), planners, trials=args.trials, time_limit=args.time,
                         iterations=args.iterations, seed_base=args.seed_base,
                         settings=parse_sets(args.set, planners))
    res = run_bench(config, args.out, workers=args.workers, scheduler=args.scheduler, plot=not args.no_plot,
                    log_time=args.log_time, progress=None if args.quiet else sys.stderr)
    mine = {(r["problem"], r["planner"]) for r in res.records}
    rows = [r for r in res.rows if (r["problem"], r["planner"]) in mine]
    if rows:
        print(format_table(rows))
    print(f"wrote {res.out / 'runs.jsonl'}" + (f", {res.summary}" if res.summary else "")
          + "".join(f", {f}" for f in res.figures))
    for r in res.errors:
        e = r["error"]
        print(f"FAILED {r['problem']} {r['planner']} seed {r['seed']}: {e['type']}: {e['message']}",
              file=sys.stderr)
    if res.errors:
        print(f"aomj bench: {len(res.errors)} run(s) raised; tracebacks are in {res.out / 'runs.jsonl'} "
              f"(rerun to retry them)", file=sys.stderr)
    if res.interrupted:
        print(f"aomj bench: interrupted; {len(res.records) - len(res.errors)} of {res.total} runs are done: "
              f"rerun the same command to resume", 
              file=sys.stderr)
    return res.exit_code


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add the ``bench`` subcommand to the ``aomj`` CLI's subparsers."""
    b = sub.add_parser("bench", help="benchmark planners on problems: seeded runs, summary.csv and figures",
                       description="Run every problem x planner x trial (seed = seed base + trial), "
                                   "streaming records to OUT/runs.jsonl (rerun to resume), then write "
                                   "OUT/summary.csv and OUT/<problem>.png.")
    b.add_argument("--problems", required=True, help="comma-separated problem names or spec paths")
    b.add_argument("--planners", required=True, help="comma-separated planner names (see `aomj planners`)")
    b.add_argument("--trials", type=int, default=10, help="runs per problem and planner (default 10)")
    b.add_argument("--time", type=float, default=None, help="time budget per run in seconds")
    b.add_argument("--iterations", type=int, default=None, help="iteration budget per run")
    b.add_argument("--out", required=True, help="output directory (resumed if it has runs.jsonl)")
    b.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: cores; 0 = in this process)")
    b.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask cluster, e.g. tcp://host:8786 (needs aomj[cluster])")
    b.add_argument("--seed-base", type=int, default=0, help="seed of trial 0 (default 0)")
    b.add_argument("--set", action="append", default=[], metavar="PLANNER:NAME=VALUE",
                   help="planner setting (NAME=VALUE alone: every planner); repeatable")
    b.add_argument("--log-time", action="store_true", help="log-scale time axis in the figures")
    b.add_argument("--no-plot", action="store_true", help="no figures (no matplotlib needed)")
    b.add_argument("--quiet", action="store_true", help="no progress output")
    b.set_defaults(func=run_cli)
    return b
