"""A benchmark from Python: seeded runs of two planners, the summary table, the records.

    python examples/bench_from_python.py [--out bench-example] [--trials 3] [--time 2]

``aomj.bench.run_bench`` runs every problem x planner x trial (seed = trial) in worker
processes, appends each run's record to OUT/runs.jsonl as it finishes (running the script
again resumes: finished runs are skipped), and writes OUT/summary.csv (and a cost-vs-time
figure per problem when matplotlib is installed). Every solved run was replayed through plain
MuJoCo by the worker; its record says whether that check passed.
"""

from __future__ import annotations

import argparse
import importlib.util

from aomj.bench import BenchConfig, run_bench
from aomj.trajectory import report_verified


def main(argv: list[str] | None = None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="bench-example", help="output folder (resumed if it has runs)")
    ap.add_argument("--problems", default="kink")
    ap.add_argument("--planners", default="ao-rrt,ao-est")
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--time", type=float, default=None, help="seconds per run")
    ap.add_argument("--iterations", type=int, default=None, help="iterations per run")
    ap.add_argument("--workers", type=int, default=None, help="worker processes (default: cores; 0: this one)")
    args = ap.parse_args(argv)
    if args.time is None and args.iterations is None:
        args.time = 2.0

    config = BenchConfig(args.problems.split(","), args.planners.split(","), trials=args.trials,
                         time_limit=args.time, iterations=args.iterations)
    outcome = run_bench(config, args.out, workers=args.workers, progress=None,
                        plot=importlib.util.find_spec("matplotlib") is not None)
    for rec in outcome.records:
        verified = rec.get("replay") is not None and report_verified(rec["replay"])
        print(f"{rec['problem']:10s} {rec['planner']:8s} seed {rec['seed']}: "
              + (f"cost {rec['cost']:.4f}, replay verified: {verified}" if rec["solved"] else "no solution"))
    print(f"{outcome.ran} runs ({outcome.skipped} already done); summary: {outcome.summary}")
    return outcome


if __name__ == "__main__":
    main()
