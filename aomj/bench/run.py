"""Running a benchmark into a folder (:func:`run_bench`) and rewriting a folder's reports from
its records without running anything (:func:`report_bench`).

A bench folder holds ``runs.jsonl`` (:mod:`aomj.bench.runlog`), each solved run's best
trajectory under ``trajectories/``, and the reports written from the records at the end:
``summary.csv``, per problem ``<problem>.png`` and ``<problem>-box.png``, and on request OMPL's
benchmark database. While a bench writes the folder it holds its lock (:mod:`aomj.bench.lock`).
Rerunning the same command resumes: finished runs are skipped, runs that raised are retried,
and a partly written last line is cut off.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from aomj.bench.config import BenchConfig, RunSpec, dedupe, validate
from aomj.bench.executors import Runner, dask_client, execute_dask, execute_inline, execute_local
from aomj.bench.lock import BenchLock
from aomj.bench.ompldb import write_ompl_db
from aomj.bench.plots import plot_boxes, plot_problem, require_matplotlib
from aomj.bench.progress import ProgressDisplay
from aomj.bench.runlog import RunLog, latest, record_key
from aomj.bench.stats import in_order, summarize, write_summary_csv
from aomj.bench.worker import Record
from aomj.errors import AomjError
from aomj.exitcodes import EXIT_FAILED, EXIT_OK, EXIT_SIGINT, EXIT_SIGTERM
from aomj.fileio import atomic_write_text
from aomj.signals import HoldSignals, Signals

__all__ = ["EXIT_RUN_ERRORS", "BenchOutcome", "report_bench", "run_bench"]

EXIT_RUN_ERRORS = EXIT_FAILED


@dataclass
class BenchOutcome:
    """What :func:`run_bench` (or :func:`report_bench`) did: the records of the requested runs
    (in the order of the configuration), the summary rows of the whole folder, the runs that
    raised, and where things were written."""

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
    db: Path | None = None
    #: a stale lock of a bench that is gone was taken over
    took_over_lock: bool = False
    files: list[Path] = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        if self.signal == signal.SIGTERM:
            return EXIT_SIGTERM
        if self.interrupted:
            return EXIT_SIGINT
        return EXIT_RUN_ERRORS if self.errors else EXIT_OK

    def outcomes(self) -> dict[str, int]:
        """The requested runs by outcome: solved, unsolved, failed (raised) and not run."""
        ok = [r for r in self.records if r.get("error") is None]
        return {"solved": sum(bool(r.get("solved")) for r in ok), "unsolved": sum(not r.get("solved") for r in ok),
                "failed": len(self.errors), "not_run": self.total - len(self.records)}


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


def trajectory_path(rec: Record) -> Path:
    """Where a run's best trajectory goes, relative to the bench folder."""
    return Path("trajectories") / rec["problem"] / f"{rec['planner'].replace('*', 'star')}-seed{rec['seed']}.json"


def _store(out: Path, log: RunLog, rec: Record) -> None:
    traj = rec.pop("trajectory", None)
    if traj is not None:
        rel = trajectory_path(rec)
        atomic_write_text(out / rel, json.dumps(traj, indent=1) + "\n")
        rec["trajectory_file"] = str(rel)
    log.append(rec)


def _out_dir(out: str | Path) -> Path:
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise AomjError(f"--out {out} exists and is not a directory")
    return out


def _cost_label(records: Sequence[Record], problem: str) -> str | None:
    """The problem's cost description, from its spec where it still loads."""
    import aomj

    arg = next((r.get("problem_arg") for r in records if r["problem"] == problem and r.get("problem_arg")), None)
    try:
        return aomj.load_problem(arg or problem).cost.description
    except (AomjError, OSError):
        return None


def _write_reports(out: Path, records: list[Record], problems: Sequence[str], planners: Sequence[str], *,
                   figure_problems: Sequence[str], cost_labels: dict[str, str], plot: bool, log_time: bool,
                   planner_order: Sequence[str], db: str | Path | None
                   ) -> tuple[list[dict[str, Any]], Path | None, list[Path], Path | None]:
    rows = summarize(records, problems, planners)
    summary = write_summary_csv(rows, out / "summary.csv") if rows else None
    figures: list[Path] = []
    if plot:
        order = dedupe([*planner_order, *planners])
        for prob in figure_problems:
            if any(r["problem"] == prob and r.get("error") is None for r in records):
                label = cost_labels.get(prob)
                figures.append(plot_problem(records, prob, out / f"{prob}.png", cost_label=label,
                                            log_time=log_time, planner_order=order))
                figures.append(plot_boxes(records, prob, out / f"{prob}-box.png", cost_label=label,
                                          planner_order=order))
    db_path = None
    if db is not None:
        write_ompl_db(records, db, problems=problems, planners=planners)
        db_path = Path(db)
    return rows, summary, figures, db_path


def run_bench(config: BenchConfig, out: str | Path, *, workers: int | None = None, scheduler: Any = None,
              plot: bool = True, log_time: bool = False, progress: TextIO | None = sys.stderr,
              runner: Runner | None = None, planner_order: Sequence[str] = (), db: str | Path | None = None,
              on_record: Callable[[Record], None] | None = None, show_finished: bool = False) -> BenchOutcome:
    """Run (or resume) a benchmark into ``out``; see the module docstring.

    Args:
        workers: local worker processes (default: ``os.cpu_count()``; 0 = in this process).
        scheduler: a Dask scheduler address (``tcp://host:port``) or ``distributed.Client``;
            when given, runs go to the cluster and ``workers`` is ignored.
        plot: write ``<problem>.png`` and ``<problem>-box.png`` for each problem of ``config``
            (needs matplotlib), with every planner ``out`` has runs of (colours in
            ``planner_order``, then config order).
        progress: where the progress display goes (None: nowhere).
        runner: replaces :func:`aomj.bench.run_one` (must be picklable for worker processes).
        db: also write OMPL's benchmark database of every run in ``out`` to this file.
        on_record: called with each run's record once it is stored.
        show_finished: the progress display prints a line per finished run too.

    Raises :class:`aomj.bench.BenchLockedError` if another bench is writing ``out``.
    """
    specs, infos = validate(config)
    if plot:
        require_matplotlib()
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise AomjError(f"workers must be a non-negative integer, got {workers!r}")
    out = _out_dir(out)
    problems = list(infos)
    planners = dedupe(p.strip() for p in config.planners if p.strip())
    with BenchLock(out, warn=progress) as lock:
        log = RunLog(out / "runs.jsonl")
        existing = log.read(repair=True, warn=progress)
        _check_compatible(existing, specs, log.path)
        done = {k for k, r in latest(existing).items() if r.get("error") is None}
        todo = [s for s in specs if s.key not in done]
        client, own_client = (dask_client(scheduler) if scheduler is not None and todo else (None, False))
        display = ProgressDisplay(len(specs), len(specs) - len(todo), progress, order=[s.key for s in specs],
                                  show_finished=show_finished)
        if progress is not None and len(todo) < len(specs):
            progress.write(f"aomj bench: resuming in {out}: {len(specs) - len(todo)} of {len(specs)} runs "
                           f"already done\n")
        interrupted = False
        ran = 0
        with Signals() as sig:
            try:
                if client is not None:
                    gen = execute_dask(todo, client, runner, on_message=display.message)
                elif workers == 0:
                    gen = execute_inline(todo, runner, on_message=display.message)
                else:
                    gen = execute_local(todo, workers, runner, on_message=display.message)
                with contextlib.closing(gen):
                    display.tick()
                    for rec in gen:
                        if rec is None:
                            display.tick()
                            continue
                        _store(out, log, rec)
                        ran += 1
                        display.record(rec)
                        if on_record is not None:
                            on_record(rec)
            except KeyboardInterrupt:
                interrupted = True
            finally:
                display.close()
                if own_client and client is not None:
                    with contextlib.suppress(Exception):
                        client.close()
        received = sig.received
        with HoldSignals() as held:  # a first Ctrl-C now waits for the reports
            all_records = list(latest(log.read()).values())
            rows, summary, figures, db_path = _write_reports(
                out, all_records, problems, planners, figure_problems=problems,
                cost_labels={p: i.cost for p, i in infos.items()}, plot=plot, log_time=log_time,
                planner_order=planner_order, db=db)
        if held.received is not None:
            interrupted, received = True, received or held.received
    rank = {s.key: i for i, s in enumerate(specs)}
    mine = sorted((r for r in all_records if record_key(r) in rank), key=lambda r: rank[record_key(r)])
    errors = [r for r in mine if r.get("error") is not None]
    files = [log.path, *([summary] if summary else []), *figures, *([db_path] if db_path else [])]
    return BenchOutcome(out, mine, rows, errors, ran, len(specs) - len(todo), len(specs), interrupted,
                        received, figures, summary, db_path, lock.stale, files)


def report_bench(out: str | Path, *, plot: bool = True, log_time: bool = False, db: str | Path | None = None,
                 problems: Sequence[str] = (), planners: Sequence[str] = (), planner_order: Sequence[str] = (),
                 progress: TextIO | None = sys.stderr) -> BenchOutcome:
    """Rewrite the reports of the bench folder ``out`` from its records, running nothing:
    ``summary.csv``, the figures of every problem in it (``plot``) and OMPL's database
    (``db``). ``problems`` and ``planners`` order the rows (the others follow as first seen).
    Takes the folder's lock like :func:`run_bench`."""
    if plot:
        require_matplotlib()
    out = _out_dir(out)
    log = RunLog(out / "runs.jsonl")
    if not log.path.exists():
        raise AomjError(f"{out}: no runs.jsonl: not a bench folder (run `aomj bench` into it first)")
    with BenchLock(out, warn=progress) as lock, HoldSignals() as held:
        records = list(latest(log.read(repair=True, warn=progress)).values())
        if not records:
            raise AomjError(f"{log.path}: no runs recorded yet")
        names = {str(r.get("problem_arg")): r["problem"] for r in records}
        probs = in_order((r["problem"] for r in records), [names.get(p, p) for p in problems])
        pls = in_order((r["planner"] for r in records), planners)
        labels = {p: lab for p in probs if (lab := _cost_label(records, p)) is not None} if plot else {}
        rows, summary, figures, db_path = _write_reports(
            out, records, probs, pls, figure_problems=probs, cost_labels=labels, plot=plot, log_time=log_time,
            planner_order=planner_order, db=db)
    errors = [r for r in records if r.get("error") is not None]
    files = [*([summary] if summary else []), *figures, *([db_path] if db_path else [])]
    return BenchOutcome(out, records, rows, errors, 0, len(records), len(records), held.received is not None,
                        held.received, figures, summary, db_path, lock.stale, files)
