#!/usr/bin/env python
"""Time to the first solution: problems x planners x seeds, with planner settings on and off.

Each run plans with one rollout thread until its first solution (or the time limit), and a
solution counts only when ``aomj.replay`` re-simulates it to the goal, touching no obstacle, at
the planner's cost. Per problem, planner and variant it prints the runs solved and verified,
the median wall seconds to the first solution (unsolved runs count as never), the median
iteration of it and the median MuJoCo steps simulated up to it (the same seed gives the same
iteration and steps on any machine, so the steps price a setting's iterations in physics
where timings are noisy). With ``--iterations``
the budget is iterations too (whichever ends first), so that which runs are solved does not
depend on the machine's load where ``--time`` is ample.

A problem is a bundled name or an acceptance task (``acc:NAME``, ``acc:all`` for every task);
a variant is ``label:SETTINGS`` with SETTINGS as ``--set`` takes them, joined by ``;``
(``off:`` is the planner's own defaults); a setting written ``PLANNER:k=v`` applies to that
planner only (the others run the variant without it).

    python scripts/first_solution.py --problems acrobot,cartpole,quadrotor --seeds 5
    python scripts/first_solution.py --problems acc:all --planners ao-est --time 10 \\
        --variant off: --variant on:goal_tournament=on
    python scripts/first_solution.py --problems acrobot,cartpole --variant off: \\
        --variant energy:ao-est:energy_tournament=on
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from pathlib import Path
from typing import Any

import aomj
from aomj.trajectory import report_verified
from aomj.exitcodes import run_script

ROOT = Path(__file__).resolve().parent.parent
TASKS = ROOT / "acceptance" / "tasks"


def problem_paths(names: list[str]) -> list[str]:
    """Bundled names as they are; ``acc:NAME`` as the task's spec path (``acc:all``: every task)."""
    out: list[str] = []
    for n in names:
        if n == "acc:all":
            out += [str(p) for p in sorted(TASKS.glob("*.toml"))]
        elif n.startswith("acc:"):
            out.append(str(TASKS / f"{n[4:]}.toml"))
        else:
            out.append(n)
    return out


def parse_variant(text: str) -> tuple[str, dict[str, str]]:
    """``label:k=v;k=v`` as (label, settings)."""
    label, _, rest = text.partition(":")
    settings = dict(kv.split("=", 1) for kv in rest.split(";") if kv.strip())
    return label, settings


def for_planner(settings: dict[str, str], planner: str) -> dict[str, str]:
    """The settings that apply to ``planner``: plain keys, and ``PLANNER:key`` ones of its own."""
    out: dict[str, str] = {}
    for k, v in settings.items():
        owner, sep, key = k.rpartition(":")
        if not sep:
            out[k] = v
        elif owner == planner:
            out[key] = v
    return out


def run_one(problem: aomj.Problem, planner: str, seed: int, time_limit: float, settings: dict[str, str],
            iterations: int | None = None) -> dict[str, Any]:
    """One run to the first solution (at most ``time_limit`` seconds and ``iterations``): its
    record, replay-verified."""
    settings = for_planner(settings, planner)
    first: list[float] = []
    res = aomj.plan(problem, planner, time_limit=time_limit, iterations=iterations, seed=seed, nthread=1,
                    settings=dict(settings),
                    on_improve=lambda t, i, c: first.append(t), stop=lambda: bool(first))
    verified = False
    if res.solved and res.trajectory is not None:
        verified = report_verified(aomj.replay(problem, res.trajectory).report())
    first_it = res.history[0][1] if res.history else None
    return {"solved": res.solved, "verified": verified, "time_to_first": res.time_to_first if verified else None,
            "iteration": first_it if verified else None, "cost": res.cost if verified else None,
            "steps": res.rollout_steps if verified else None, "iterations": res.iterations,
            "rollout_steps": res.rollout_steps, "extensions": res.extensions}


def median_never(vals: list[float | None]) -> float:
    """Median with None (unsolved) as +inf."""
    return statistics.median([math.inf if v is None else v for v in vals]) if vals else math.inf


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Time to the first solution, with settings on and off")
    ap.add_argument("--problems", default="acrobot,cartpole,quadrotor", help="comma-separated; acc:NAME, acc:all")
    ap.add_argument("--planners", default="ao-rrt,ao-est", help="comma-separated planner names")
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0 .. N-1")
    ap.add_argument("--time", type=float, default=15.0, help="seconds per run at most")
    ap.add_argument("--iterations", type=int, help="iterations per run at most (a budget the machine's load does not change)")
    ap.add_argument("--variant", action="append", default=[],
                    help="label:k=v;k=v planner settings (repeatable; default: off: alone)")
    ap.add_argument("--json", type=Path, help="write every run here (one JSON line each)")
    args = ap.parse_args(argv)
    variants = [parse_variant(v) for v in (args.variant or ["off:"])]
    planners = [p for p in args.planners.split(",") if p]
    out = args.json.open("w") if args.json else None
    print("| problem | planner | variant | solved | median s to first | median iteration of first "
          "| median MuJoCo steps to first |")
    print("|---|---|---|---|---|---|---|")
    for path in problem_paths([p for p in args.problems.split(",") if p]):
        problem = aomj.load_problem(path)
        name = Path(path).stem
        for planner in planners:
            recs: dict[str, list[dict[str, Any]]] = {label: [] for label, _ in variants}
            for seed in range(args.seeds):  # variants interleaved, so that they share the machine's minutes
                for label, settings in variants:
                    rec = run_one(problem, planner, seed, args.time, settings, args.iterations)
                    rec.update(problem=name, planner=planner, variant=label, seed=seed)
                    recs[label].append(rec)
                    if out:
                        out.write(json.dumps(rec) + "\n")
                        out.flush()
            for label, rs in recs.items():
                ok = sum(r["verified"] for r in rs)
                t = median_never([r["time_to_first"] for r in rs])
                it = median_never([r["iteration"] for r in rs])
                steps = median_never([r["steps"] for r in rs])
                print(f"| {name} | {planner} | {label} | {ok}/{len(rs)} | {t:.3g} | {it:.6g} | {steps:.4g} |",
                      flush=True)
    if out:
        out.close()
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
