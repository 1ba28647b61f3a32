"""``aomj bench``: seeded benchmark runs of planners on problems, a summary table, figures and
OMPL's benchmark database.

Each run (problem, planner, seed) is one :func:`aomj.plan` call in a worker (a local process,
a Dask worker, or this process with ``workers=0``) with ``nthread=1``. Its record (one JSON
line in ``OUT/runs.jsonl``) holds the settings, the outcome, the improvement history, the final
counters, a replay check of the best trajectory, versions, host and timestamps. Records are
appended as runs finish (one write, flush, fsync), so an interrupted benchmark loses only the
runs in flight, and rerunning the same command resumes. ``OUT/summary.csv``, the figures
and, on request, the database are rewritten atomically at the end.

Python use::

    from aomj.bench import BenchConfig, run_bench
    out = run_bench(BenchConfig(["kink"], ["ao-rrt", "ao-est"], trials=3, time_limit=5.0), "out/b")
    print(out.rows)            # the summary rows, as written to summary.csv

The modules, one concept each: :mod:`~aomj.bench.config` (what to run),
:mod:`~aomj.bench.worker` (one run), :mod:`~aomj.bench.executors` (where runs execute),
:mod:`~aomj.bench.runlog` (the records), :mod:`~aomj.bench.lock` (the folder's lock),
:mod:`~aomj.bench.stats` (summary statistics), :mod:`~aomj.bench.plots` (figures),
:mod:`~aomj.bench.ompldb` (OMPL's database), :mod:`~aomj.bench.progress` (the live display),
:mod:`~aomj.bench.run` (the run loop and the reports) and :mod:`~aomj.bench.cli` (the
subcommand).
"""

from __future__ import annotations

from aomj.bench.cli import add_parser, format_table, outcome_json, parse_sets, run_cli
from aomj.bench.config import BenchConfig, ProblemInfo, RunKey, RunSpec, validate
from aomj.bench.executors import OnMessage, Runner, dask_client, execute_dask, execute_inline, execute_local
from aomj.bench.lock import LOCK_NAME, BenchLock, BenchLockedError, LockHolder
from aomj.bench.ompldb import write_ompl_db
from aomj.bench.plots import (plain_log_ticks, plot_boxes, plot_curves, plot_problem, require_matplotlib,
                              save_figure, time_grid)
from aomj.bench.progress import ProgressDisplay
from aomj.bench.run import EXIT_RUN_ERRORS, BenchOutcome, report_bench, run_bench, trajectory_path
from aomj.bench.runlog import RunLog, latest, load_records, record_key
from aomj.bench.stats import (CHECKPOINTS, budget_axis, cost_at, cost_matrix, final_cost, summarize,
                              summary_columns, write_summary_csv)
from aomj.bench.worker import RECORD_FORMAT, Record, error_record, run_one, versions

__all__ = [
    "CHECKPOINTS", "EXIT_RUN_ERRORS", "LOCK_NAME", "RECORD_FORMAT", "BenchConfig", "BenchLock", "BenchLockedError",
    "BenchOutcome", "LockHolder", "OnMessage", "ProblemInfo", "ProgressDisplay", "Record", "RunKey", "RunLog",
    "RunSpec", "Runner", "add_parser", "budget_axis", "cost_at", "cost_matrix", "dask_client", "error_record",
    "execute_dask", "execute_inline", "execute_local", "final_cost", "format_table", "latest", "load_records",
    "outcome_json", "parse_sets", "plain_log_ticks", "plot_boxes", "plot_curves", "plot_problem", "record_key",
    "report_bench", "require_matplotlib", "run_bench", "run_cli", "run_one", "save_figure", "summarize",
    "summary_columns", "time_grid", "trajectory_path", "validate", "versions", "write_ompl_db",
    "write_summary_csv",
]
