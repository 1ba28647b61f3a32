"""Run the acceptance tasks: every task x seed x planner through ``aomj.plan``, each result
re-simulated by ``aomj.replay``, one JSON line per run, and the table for docs/acceptance.md.

    python acceptance/fetch.py
    python acceptance/run.py --out acceptance-runs [--tasks a,b] [--seeds 5] [--time 60]
                             [--planners ao-rrt,ao-est]

Runs go one after another, each on one rollout thread. ``OUT/runs.jsonl`` gets a line per run
(and per task that does not load); a run already there is not run again, so an interrupted
suite resumes. ``OUT/table.md`` is the table: per task and planner, the runs solved and
replay-verified, the median time to the first solution and the median cost at 10 s and at the
time limit, over the verified runs.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import aomj  # noqa: E402
from aomj.trajectory import report_verified  # noqa: E402

import specs  # noqa: E402


def run_one(problem: aomj.Problem, task: str, planner: str, seed: int, time_limit: float,
            checkpoints: list[float], nthread: int) -> dict[str, Any]:
    """Plan once and replay-verify the result; the JSON record of the run."""
    res = aomj.plan(problem, planner, time_limit=time_limit, seed=seed, nthread=nthread)
    rec: dict[str, Any] = {"task": task, "planner": planner, "seed": seed, "time": time_limit,
                           "solved": res.solved, "verified": False, "cost": res.cost if res.solved else None,
                           "time_to_first": res.time_to_first,
                           "cost_at": {f"{t:g}": (None if math.isinf(res.cost_at(t)) else res.cost_at(t))
                                       for t in checkpoints},
                           "iterations": res.iterations, "nodes": res.nodes, "extensions": res.extensions,
                           "feasible": res.feasible, "collided": res.collided, "out_of_bounds": res.out_of_bounds,
                           "diverged": res.diverged, "wall_time": res.wall_time}
    if res.solved and res.trajectory is not None:
        rep = aomj.replay(problem, res.trajectory).report()
        rec["replay"] = rep
        rec["verified"] = report_verified(rep)
    return rec


def _median(xs: list[float]) -> float | None:
    return statistics.median(xs) if xs else None


def _fmt(x: float | None, unit: str = "") -> str:
    return "-" if x is None else f"{x:.3g}{unit}"


def table(records: list[dict[str, Any]], checkpoints: list[float]) -> str:
    """The markdown table of a suite's records (see the module docstring)."""
    errors = {r["task"]: r["error"] for r in records if "error" in r}
    runs = [r for r in records if "error" not in r]
    keys = sorted({(r["task"], r["planner"]) for r in runs})
    head = ["task", "planner", "solved (replay-verified)", "time to first (s)"] + \
        [f"cost at {t:g} s" for t in checkpoints]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for task, planner in keys:
        rs = [r for r in runs if r["task"] == task and r["planner"] == planner]
        ok = [r for r in rs if r["verified"]]
        unverified = sum(1 for r in rs if r["solved"] and not r["verified"])
        solved = f"{len(ok)}/{len(rs)}" + (f" ({unverified} solved but NOT verified)" if unverified else "")
        cells = [task, planner, solved, _fmt(_median([r["time_to_first"] for r in ok]))]
        for t in checkpoints:
            vals = [r["cost_at"][f"{t:g}"] for r in ok if r["cost_at"].get(f"{t:g}") is not None]
            cells.append(_fmt(_median(vals)) + (f" ({len(vals)}/{len(rs)})" if 0 < len(vals) < len(rs) else ""))
        lines.append("| " + " | ".join(cells) + " |")
    for task, err in sorted(errors.items()):
        lines.append(f"| {task} | - | does not load: {' '.join(err.split())[:200]} |" + " |" * (len(head) - 3))
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Run the acceptance tasks and write their table")
    ap.add_argument("--out", type=Path, required=True, help="folder for runs.jsonl and table.md")
    ap.add_argument("--tasks", default="", help="comma-separated task names (default: all)")
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0 .. N-1")
    ap.add_argument("--time", type=float, default=60.0, help="seconds per run")
    ap.add_argument("--planners", default="ao-rrt,ao-est", help="comma-separated planner names")
    ap.add_argument("--nthread", type=int, default=1, help="rollout threads per run")
    args = ap.parse_args(argv)
    paths = specs.task_paths([t for t in args.tasks.split(",") if t])
    planners = [p for p in args.planners.split(",") if p]
    checkpoints = sorted({t for t in (10.0, args.time) if t <= args.time})
    args.out.mkdir(parents=True, exist_ok=True)
    log = args.out / "runs.jsonl"
    done: list[dict[str, Any]] = []
    if log.exists():
        done = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    have = {(r["task"], r.get("planner"), r.get("seed"), r.get("time")) for r in done}
    records = [r for r in done if r["task"] in {p.stem for p in paths}]
    with log.open("a") as out:
        def emit(rec: dict[str, Any]) -> None:
            line = json.dumps(rec)
            print(line, flush=True)
            out.write(line + "\n")
            out.flush()
            records.append(rec)

        for path in paths:
            task = path.stem
            todo = [(pl, s) for pl in planners for s in range(args.seeds) if (task, pl, s, args.time) not in have]
            if not todo:
                continue
            try:
                problem = aomj.load_problem(path)
                records[:] = [r for r in records if not (r["task"] == task and "error" in r)]
            except aomj.AomjError as e:
                if (task, None, None, None) not in have:
                    emit({"task": task, "error": str(e).replace(str(path), path.name), "new_forms": specs.new_forms(specs.read(path)),
                          "names": specs.check_names(path)})
                continue
            for planner, seed in todo:
                t0 = time.perf_counter()
                rec = run_one(problem, task, planner, seed, args.time, checkpoints, args.nthread)
                rec["elapsed"] = time.perf_counter() - t0
                emit(rec)
    (args.out / "table.md").write_text(table(records, checkpoints))
    print(f"wrote {args.out / 'table.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
