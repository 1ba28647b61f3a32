"""``aomj bench``: the subcommand's options (:func:`add_parser`) and what it does
(:func:`run_cli`): run or resume a bench, or with ``--report-only`` rewrite a folder's reports;
then the summary table (or with ``--json`` one JSON object) on stdout and the failed runs on
stderr."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

from aomj.bench.config import BenchConfig
from aomj.bench.run import BenchOutcome, report_bench, run_bench
from aomj.bench.worker import jsonable
from aomj.errors import AomjError, SettingsError
from aomj.exitcodes import EPILOG

__all__ = ["add_parser", "format_table", "outcome_json", "parse_sets", "run_cli"]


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


def _names(s: str | None) -> list[str]:
    return [x.strip() for x in (s or "").split(",") if x.strip()]


def outcome_json(res: BenchOutcome, rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """What ``aomj bench --json`` prints: the summary rows, the runs by outcome, the files
    written, the failed runs and the exit status."""
    return jsonable({
        "out": str(res.out), "total": res.total, "ran": res.ran, "skipped": res.skipped,
        "outcomes": res.outcomes(), "interrupted": res.interrupted, "exit_code": res.exit_code,
        "rows": list(rows), "files": [str(f) for f in res.files],
        "errors": [{"problem": r["problem"], "planner": r["planner"], "seed": r["seed"],
                    "type": r["error"]["type"], "message": r["error"]["message"]} for r in res.errors],
    })


def run_cli(args: argparse.Namespace) -> int:
    """``aomj bench``: run (or report), print the table (or the JSON object) and any failed
    runs; the exit status."""
    planners, problems = _names(args.planners), _names(args.problems)
    progress = None if args.quiet else sys.stderr
    debug = bool(getattr(args, "debug", False))
    if args.report_only:
        res = report_bench(args.out, plot=not args.no_plot, log_time=args.log_time, db=args.db,
                           problems=problems, planners=planners, progress=progress)
        rows = res.rows
    else:
        if not problems or not planners:
            missing = " and ".join(f for f, v in (("--problems", problems), ("--planners", planners)) if not v)
            raise AomjError(f"bench: give {missing} (or --report-only to rewrite the reports of --out)")
        config = BenchConfig(problems, planners, trials=args.trials, time_limit=args.time,
                             iterations=args.iterations, seed_base=args.seed_base,
                             settings=parse_sets(args.set, planners))
        res = run_bench(config, args.out, workers=args.workers, scheduler=args.scheduler, plot=not args.no_plot,
                        log_time=args.log_time, progress=progress, db=args.db)
        mine = {(r["problem"], r["planner"]) for r in res.records}
        rows = [r for r in res.rows if (r["problem"], r["planner"]) in mine]
    if args.json:
        print(json.dumps(outcome_json(res, rows)))
    else:
        if rows:
            print(format_table(rows))
        print("wrote " + ", ".join(str(f) for f in res.files))
    for r in res.errors:
        e = r["error"]
        print(f"FAILED {r['problem']} {r['planner']} seed {r['seed']}: {e['type']}: {e['message']}",
              file=sys.stderr)
        if debug and e.get("traceback"):
            print(e["traceback"].rstrip(), file=sys.stderr)
    if res.errors:
        hint = "" if debug else " (--debug shows them)"
        print(f"aomj bench: {len(res.errors)} run(s) raised; tracebacks are in {res.out / 'runs.jsonl'}{hint} "
              f"(rerun to retry them)", file=sys.stderr)
    if res.interrupted:
        print(f"aomj bench: interrupted; {len(res.records) - len(res.errors)} of {res.total} runs are done: "
              f"rerun the same command to resume", file=sys.stderr)
    return res.exit_code


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add the ``bench`` subcommand to the ``aomj`` CLI's subparsers."""
    b = sub.add_parser("bench", help="benchmark planners on problems: seeded runs, summary.csv and figures",
                       description="Run every problem x planner x trial (seed = seed base + trial), "
                                   "streaming records to OUT/runs.jsonl (rerun to resume), then write "
                                   "OUT/summary.csv, OUT/<problem>.png and OUT/<problem>-box.png.",
                       epilog=EPILOG)
    b.add_argument("--problems", default=None, help="comma-separated problem names or spec paths")
    b.add_argument("--planners", default=None, help="comma-separated planner names (see `aomj planners`)")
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
    b.add_argument("--db", default=None, metavar="FILE",
                   help="also write OMPL's benchmark database of every run in OUT (Planner Arena reads it)")
    b.add_argument("--report-only", action="store_true",
                   help="run nothing: rewrite OUT's summary, figures and --db from its runs.jsonl")
    b.add_argument("--log-time", action="store_true", help="log-scale time axis in the figures")
    b.add_argument("--no-plot", action="store_true", help="no figures (no matplotlib needed)")
    b.add_argument("--quiet", action="store_true", help="no progress output")
    b.add_argument("--json", action="store_true", help="print the outcome as one JSON object")
    b.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show tracebacks for errors and failed runs")
    b.set_defaults(func=run_cli)
    return b
