"""A feasible planner of your own, made asymptotically optimal by the AO-x meta-planner.

    python examples/custom_planner.py [--problem kink] [--iterations 3000]

A feasible planner implements one method, ``iterate(bound)``: grow the tree a little under the
cost bound. This one is kinodynamic RRT in a dozen lines, in state-cost space as the paper's
AO-RRT: draw a target (a random state, now and then a goal state, and under a bound a random
cost below it), find the nearest node by brute force over the tree's arrays, roll a few random
controls out from it in one batched MuJoCo call, and keep the useful extension that ends
nearest the target. AO-x (``register_feasible``) runs it under a shrinking cost bound and prunes
what the bound rules out, so its answers keep improving; the script prints them next to the
built-in AO-RRT's (KD-tree nearest neighbours, informed sampling, batches and more).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field

import numpy as np

import aomj
from aomj.planners import FeasiblePlanner, register_feasible


@dataclass
class SmallRRTSettings:
    controls: int = field(default=4, metadata={"help": "random controls tried per iteration, in one batch"})
    goal_bias: float = field(default=0.1, metadata={"help": "share of the targets drawn in the goal region"})

    def validate(self) -> None:
        if self.controls < 1 or not 0.0 <= self.goal_bias <= 1.0:
            raise aomj.SettingsError(f"controls must be >= 1 and goal_bias in [0, 1], got {self}")


class SmallRRT(FeasiblePlanner):
    """Kinodynamic RRT in state-cost space with brute-force nearest neighbours."""

    Settings = SmallRRTSettings

    def iterate(self, bound: float) -> np.ndarray:
        ctx, s = self.ctx, self.settings
        p, tree, rng = ctx.problem, ctx.tree, ctx.rng
        n = len(tree)
        if rng.random() < s.goal_bias:
            target = p.goal.sample(rng, 1, p.space.lower, p.space.upper)[0]
        else:
            target = p.space.sample(rng, 1)[0]
        d2 = p.space.distance(tree.x[:n], target) ** 2
        if np.isfinite(bound):  # under a bound the target gets a cost too: the nearest node is cheap
            d2 = d2 + p.cost_weight * (tree.cost[:n] - rng.uniform(0.0, bound)) ** 2
        near = int(np.argmin(d2))
        cand = ctx.extend(np.full(s.controls, near), bound)  # rolled out by MuJoCo, checked against the bound
        ok = np.flatnonzero(cand.ok)
        if len(ok) > 1:
            ok = ok[[int(np.argmin(p.space.distance(cand.ext.x[ok], target)))]]
        return ctx.insert(cand, ok)


def main(argv: list[str] | None = None) -> dict[str, aomj.PlanResult]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default="kink")
    ap.add_argument("--iterations", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    register_feasible("ao-small-rrt", SmallRRT, "AO-x over a dozen-line RRT (examples/custom_planner.py)")
    problem = aomj.load_problem(args.problem)
    out = {}
    for name in ("ao-small-rrt", "ao-rrt"):
        res = aomj.plan(problem, name, iterations=args.iterations, seed=args.seed)
        out[name] = res
        if res.solved:
            check = aomj.replay(problem, res.trajectory)
            assert check.reached_goal and check.obstacle_contacts == 0
            assert abs(check.cost - res.cost) <= 1e-9 * max(1.0, res.cost)
        costs = " > ".join(f"{c:.3f}" for _, _, c in res.history[:6]) + (" ..." if len(res.history) > 6 else "")
        print(f"{name:12s} {'cost %.4f' % res.cost if res.solved else 'no solution'} after {res.iterations} "
              f"iterations ({res.nodes} nodes); improvements: {costs or '-'}")
    return out


if __name__ == "__main__":
    main()
