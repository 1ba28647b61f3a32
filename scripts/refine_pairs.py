#!/usr/bin/env python
"""Paired runs of path refinement, off against on, under a budget of rollouts.

Every run of a pair gets the same seed and the same budget of charged extensions: the search's
own extensions plus refinement's (each of its batches charged as a full one of
``refine_variants``, as the refiner counts them). So both runs do the same rollout work, and a
run depends on its seed alone (no timing): the costs are reproducible on any machine.

    python scripts/refine_pairs.py --problems kink,pendulum --planners ao-rrt --seeds 5 \\
        --extensions 12000 --variant on:refine=true --variant share:refine=true,refine_budget=share

A variant is ``LABEL:NAME=VALUE,...`` (settings for both planners); "off" (refine = false) is
run first unless ``--no-off``. Per problem and planner it prints each variant's costs over the seeds, their
median, and refinement's share of the charged extensions, its rounds and improving rounds, and
the rounds each kind of change won.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import numpy as np

import aomj
from aomj.planners.anytime import Budget
from aomj.settings import make_settings
from aomj.exitcodes import run_script


def charged(runner: Any) -> int:
    """The run's extensions with refinement's batches charged in full."""
    c = runner.ctx.counters.extensions
    ref = getattr(runner, "refiner", None)
    if ref is not None:
        c += ref.extensions - ref.rolled
    return int(c)


def run(problem: aomj.Problem, planner: str, seed: int, extensions: int, settings: dict[str, Any]
        ) -> tuple[float, float, int, int, float, dict[str, int]]:
    """(cost, share of charged extensions refinement took, rounds, improving rounds, wall s,
    the rounds each kind of change won)."""
    info = aomj.get_planner(planner)
    s: Any = make_settings(info.settings, problem.planner_defaults.get(info.name, {}), settings)
    runner: Any = info.factory(problem, s, np.random.default_rng(seed), 1)
    box: list[Any] = [runner]
    t = time.perf_counter()
    res = runner.run(Budget(stop=lambda: charged(box[0]) >= extensions), seed=seed)
    wall = time.perf_counter() - t
    ref = getattr(runner, "refiner", None)
    if ref is None:
        return res.cost, 0.0, 0, 0, wall, {}
    return res.cost, ref.extensions / max(1, charged(runner)), ref.rounds, ref.improvements, wall, dict(ref.won)


def parse_variant(text: str) -> tuple[str, dict[str, Any]]:
    label, _, rest = text.partition(":")
    out: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        k, _, v = item.partition("=")
        out[k.strip()] = v.strip()
    return label, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problems", default="kink,box,pendulum,double_integrator")
    ap.add_argument("--planners", default="ao-rrt,ao-est")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--extensions", default="12000",
                    help="charged extensions per run: one number, or PROBLEM=N,... (others: 12000)")
    ap.add_argument("--variant", action="append", default=[], metavar="LABEL:NAME=VALUE,...",
                    help="a refinement variant to pair with off (repeatable)")
    ap.add_argument("--no-off", action="store_true", help="leave out the run with refinement off")
    args = ap.parse_args()
    budgets: dict[str, int] = {}
    default = 12000
    for item in args.extensions.split(","):
        if "=" in item:
            k, v = item.split("=")
            budgets[k] = int(v)
        else:
            default = int(item)
    variants = ([] if args.no_off else [("off", {"refine": "false"})]) + [parse_variant(v) for v in args.variant or ["on:refine=true"]]
    for pname in args.problems.split(","):
        problem = aomj.load_problem(pname)
        ext = budgets.get(pname, default)
        for planner in args.planners.split(","):
            print(f"\n{pname}, {planner}, {ext} charged extensions a run")
            for label, settings in variants:
                rows = [run(problem, planner, seed, ext, settings) for seed in range(args.seeds)]
                costs = [r[0] for r in rows]
                share = statistics.median(r[1] for r in rows)
                won: dict[str, int] = {}
                for r in rows:
                    for kind, n in r[5].items():
                        won[kind] = won.get(kind, 0) + n
                wins = ", ".join(f"{k} {n}" for k, n in sorted(won.items(), key=lambda kv: -kv[1]) if n)
                print(f"  {label:<10} median {statistics.median(costs):8.4f}  costs "
                      + " ".join(f"{c:.4g}" for c in costs)
                      + f"  | refine share {share:.2f}, rounds {sum(r[2] for r in rows)},"
                        f" improving {sum(r[3] for r in rows)}, wall {sum(r[4] for r in rows):.1f} s"
                      + (f" | won: {wins}" if wins else ""), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(run_script(main))
