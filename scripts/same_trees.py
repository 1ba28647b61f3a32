"""Digests of the trees the paper's six bundled problems grow under AO-RRT and AO-EST.

Every tree change (each added node's uid, parent, state and cost; each pruned uid; each new
best path), in order, bit for bit, plus the run's counters, cost and trajectory, under fixed
seeds and iteration budgets. ``--save FILE`` writes them; ``--check FILE`` compares against a
saved set and exits 1 on any difference, so a change meant to be a pure speed-up can be checked
to grow the same trees as before it.

    python scripts/same_trees.py --save before.json     # on the old code
    python scripts/same_trees.py --check before.json    # on the new code
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

import aomj
from aomj.events import TreeDigest

PROBLEMS = ("kink", "box", "dubins", "double_integrator", "pendulum", "flappy")
# (planner, iterations): AO-EST's iterations are one extension, AO-RRT's one target
PLANNERS = (("ao-rrt", 8000), ("ao-est", 800))
SEEDS = (0, 1)


def digest(problem: aomj.Problem, planner: str, iterations: int, seed: int) -> dict[str, object]:
    """One run's digest and the numbers a reader can compare at a glance."""
    d = TreeDigest()
    r = aomj.plan(problem, planner, iterations=iterations, seed=seed, nthread=1, listeners=[d])
    counters = {k: getattr(r, k) for k in ("iterations", "nodes", "pruned", "rollout_steps", "extensions",
                                           "feasible", "collided", "out_of_bounds", "diverged")}
    if r.solved:
        tr = r.trajectory
        for k in ("controls", "steps", "states", "costs", "start_state"):
            d.h.update(np.ascontiguousarray(getattr(tr, k)).tobytes())
    d.h.update(repr([(i, c) for _, i, c in r.history]).encode())
    return {"tree": d.h.hexdigest(), "cost": r.cost if r.solved else None, **counters}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--save", help="write the digests to this JSON file")
    ap.add_argument("--check", help="compare against the digests in this JSON file")
    ap.add_argument("--problems", default=",".join(PROBLEMS), help="comma-separated bundled problems")
    a = ap.parse_args(argv)
    want = json.load(open(a.check)) if a.check else None
    got: dict[str, object] = {}
    bad = 0
    for name in a.problems.split(","):
        problem = aomj.load_problem(name)
        for planner, iterations in PLANNERS:
            for seed in SEEDS:
                key = f"{name} {planner} {iterations} seed {seed}"
                got[key] = g = digest(problem, planner, iterations, seed)
                same = "" if want is None else (" same" if want.get(key) == g else " DIFFERENT")
                bad += same == " DIFFERENT"
                print(f"{key}: cost {g['cost']} nodes {g['nodes']} {str(g['tree'])[:12]}{same}", flush=True)
    if a.save:
        with open(a.save, "w") as f:
            json.dump(got, f, indent=1)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
