"""A cost of your own: the double integrator charged for time and for control effort.

    python examples/custom_cost.py [--iterations 60000] [--effort 0.02]

The cost is a vectorised Python function named in the problem's TOML spec
(``[cost] type = "callable"``, ``function = "custom_cost:time_and_effort"``): it gets the
planning states before and after every simulated step of a whole batch of rollouts, and the
batch's controls, and returns each step's cost. The script writes that spec into a temporary
folder (its model is the bundled double integrator's, named by its path), plans under the
bundled time cost and under time plus effort with the same seed, and prints what each answer
spends: effort-charged answers trade a little time for gentler pushes.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

import aomj

#: weight of the effort term, s per (m/s^2)^2 s; the script's --effort sets it
EFFORT = 0.02


def time_and_effort(x0: np.ndarray, x1: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """Per-step cost ``dt * (1 + EFFORT * |u|^2)``.

    ``x0``, ``x1``: (B, T, n) planning states before and after each step; ``u``: (B, nu), the
    control held over the whole extension; returns (B, T).
    """
    per_step = dt * (1.0 + EFFORT * np.sum(np.asarray(u, dtype=float) ** 2, axis=-1))
    return np.broadcast_to(per_step[:, None], np.shape(x0)[:2])


SPEC = '''name = "double_integrator_effort"
model = "{model}"
description = "2-D double integrator, |u_i| <= 5, charged for time and effort"

[start]
qpos = [0.06, 0.25]
qvel = [0.0, 0.0]

[state]
coordinates = ["x", "y", "x.vel", "y.vel"]
[state.bounds]
x = [0.0, 1.0]
y = [0.0, 1.0]
"x.vel" = [-1.0, 1.0]
"y.vel" = [-1.0, 1.0]

[goal]
type = "ball"
center = {{ x = 0.94, y = 0.25, "x.vel" = 0.0, "y.vel" = 0.0 }}
radius = 0.2

[controls]
duration = [0.0, 0.5]

[cost]
type = "callable"
function = "custom_cost:time_and_effort"

[heuristic]                 # a lower bound on the time to go is one on time + effort too
type = "straight_line"
coordinates = ["x", "y"]
scale = 0.7071067811865476  # 1 / sqrt(2): speed <= sqrt(2) inside the velocity bounds
'''


def effort(problem: aomj.Problem, traj: aomj.Trajectory) -> float:
    """The integral of |u|^2 over the replayed trajectory, (m/s^2)^2 s."""
    rep = aomj.replay(problem, traj)
    return float(np.sum(rep.ctrl[:-1] ** 2) * problem.dt)


def main(argv: list[str] | None = None) -> dict[str, dict[str, float]]:
    global EFFORT
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=60000)
    ap.add_argument("--effort", type=float, default=EFFORT, help="weight of the effort term")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    EFFORT = args.effort
    # the spec names this file's function as custom_cost:...; so its folder must be importable
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    sys.modules.setdefault("custom_cost", sys.modules[__name__])

    bundled = aomj.load_problem("double_integrator")
    out: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "double_integrator_effort.toml"
        spec.write_text(SPEC.format(model=(bundled.spec_path.parent / "double_integrator.xml").as_posix()))
        mine = aomj.load_problem(spec)
        same = dict(bundled.planner_defaults.get("ao-rrt", {}))  # the bundled problem's AO-RRT settings for both
        for problem in (bundled, mine):
            res = aomj.plan(problem, "ao-rrt", iterations=args.iterations, seed=args.seed, settings=same)
            assert res.solved, problem.name
            check = aomj.replay(problem, res.trajectory)
            assert check.reached_goal and abs(check.cost - res.cost) <= 1e-9 * res.cost
            row = {"cost": res.cost, "time": res.trajectory.duration, "effort": effort(problem, res.trajectory)}
            out[problem.name] = row
            print(f"{problem.name:26s} cost {row['cost']:6.3f}: {row['time']:5.2f} s, "
                  f"effort {row['effort']:6.2f} (m/s^2)^2 s")
    return out


if __name__ == "__main__":
    main()
