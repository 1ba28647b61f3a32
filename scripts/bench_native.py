#!/usr/bin/env python
"""Benchmark AO-RRT and AO-EST on the six MuJoCo-native problems (issue 6).

Every (problem, planner, seed) runs for its problem's budget (``BUDGET``) with one rollout
thread, in ``--workers`` worker processes; every solution is replayed through plain
``mujoco.mj_step`` (``aomj.replay``) and counts as verified when the replay reaches the goal,
touches no obstacle and gives the planner's cost (relative 1e-6). Prints a markdown table
(solved k/N, median time to the first solution over the solved runs, median cost at the end
of the budget over all runs -- inf when under half solved --, replay-verified) and writes
``out/bench_native/summary.json`` with every run.

    nice python scripts/bench_native.py                        # 6 problems x 2 planners x 5 seeds
    nice python scripts/bench_native.py --problems car --planners ao-est --seeds 3 --time 20
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import aomj
from aomj.trajectory import report_verified

PROBLEMS = ["cartpole", "acrobot", "quadrotor", "car", "pusher", "arm"]
PLANNERS = ["ao-rrt", "ao-est"]
# wall seconds per run (2 workers on a 2-core machine shared with others, load ~4): 30 s each.
# Issue-6 run: every (problem, planner) solved >= 4/5 except quadrotor/ao-rrt 3/5 (5/5 at 60 s
# is the slowest case; see the report).
BUDGET = {"cartpole": 30.0, "acrobot": 30.0, "quadrotor": 30.0, "car": 30.0, "pusher": 30.0, "arm": 30.0}


def run_one(problem_name: str, planner: str, seed: int, budget: float) -> dict:
    """One seeded run plus its replay check (in a worker process)."""
    problem = aomj.load_problem(problem_name)
    r = aomj.plan(problem, planner, time_limit=budget, seed=seed, nthread=1)
    rep = None
    verified = None
    if r.solved:
        rep = aomj.replay(problem, r.trajectory).report()
        verified = report_verified(rep)
    return {"problem": problem_name, "planner": planner, "seed": seed, "budget_s": budget,
            "solved": r.solved, "cost": r.cost if r.solved else None, "time_to_first_s": r.time_to_first,
            "iterations": r.iterations, "nodes": r.nodes, "wall_s": r.wall_time,
            "history": [[t, it, c] for t, it, c in r.history], "replay": rep, "replay_verified": verified}


def median_or_inf(vals: list[float], n: int) -> float:
    """Median over n runs where the missing ones count as +inf (inf when under half solved)."""
    full = sorted(vals) + [math.inf] * (n - len(vals))
    return statistics.median(full) if full else math.inf


def summarize(runs: list[dict], problems: list[str], planners: list[str]) -> list[dict]:
    rows = []
    for prob in problems:
        for pl in planners:
            rs = [r for r in runs if r["problem"] == prob and r["planner"] == pl]
            if not rs:
                continue
            solved = [r for r in rs if r["solved"]]
            rows.append({
                "problem": prob, "planner": pl, "budget_s": rs[0]["budget_s"], "runs": len(rs),
                "solved": len(solved),
                "median_time_to_first_s": statistics.median(r["time_to_first_s"] for r in solved) if solved else None,
                "median_cost": median_or_inf([r["cost"] for r in solved], len(rs)),
                "replay_verified": f"{sum(bool(r['replay_verified']) for r in solved)}/{len(solved)}",
            })
    return rows


def table(rows: list[dict]) -> str:
    out = ["| problem | planner | budget (s) | solved | median time to first (s) | median cost at end | replay-verified |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        t = "-" if r["median_time_to_first_s"] is None else f"{r['median_time_to_first_s']:.2f}"
        c = "inf" if not math.isfinite(r["median_cost"]) else f"{r['median_cost']:.4g}"
        out.append(f"| {r['problem']} | {r['planner']} | {r['budget_s']:g} | {r['solved']}/{r['runs']} | {t} | {c} "
                   f"| {r['replay_verified']} |")
    return "\n".join(out)


def _finite(v):
    """JSON-safe copy: non-finite floats become null."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite(x) for x in v]
    return v


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", default=",".join(PROBLEMS))
    ap.add_argument("--planners", default=",".join(PLANNERS))
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--time", type=float, default=None, help="override every problem's budget (s)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="out/bench_native")
    args = ap.parse_args(argv)
    problems = [p for p in args.problems.split(",") if p]
    planners = [p for p in args.planners.split(",") if p]
    for p in problems:
        if p not in BUDGET and args.time is None:
            ap.error(f"no budget for {p!r}: give --time")
    jobs = [(prob, pl, seed, args.time if args.time is not None else BUDGET[prob])
            for prob in problems for pl in planners for seed in range(args.seeds)]
    # longest first, so the two workers finish together
    jobs.sort(key=lambda j: -j[3])
    t0 = time.perf_counter()
    runs = []
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        futs = [ex.submit(run_one, *j) for j in jobs]
        for f in futs:
            r = f.result()
            runs.append(r)
            ttf = "-" if r["time_to_first_s"] is None else f"{r['time_to_first_s']:.1f}s"
            print(f"  {r['problem']:10s} {r['planner']:7s} seed {r['seed']}: solved={r['solved']} first={ttf} "
                  f"cost={r['cost']} verified={r['replay_verified']} nodes={r['nodes']}", file=sys.stderr, flush=True)
    rows = summarize(runs, problems, planners)
    print(table(rows))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = {"command": " ".join(sys.argv), "seeds": args.seeds, "workers": args.workers,
               "wall_s": time.perf_counter() - t0, "rows": rows, "runs": runs}
    (out / "summary.json").write_text(json.dumps(_finite(summary), indent=1))
    print(f"\nwrote {out / 'summary.json'} ({summary['wall_s']:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
