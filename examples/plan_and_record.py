"""Plan, record the search for rerun, check the answer through plain MuJoCo, and export it.

    python examples/plan_and_record.py [--problem kink] [--time 5] [--out-dir .]

Writes ``<problem>.json`` (the trajectory), ``<problem>.rrd`` (open it with ``rerun
<problem>.rrd``: the tree growing in the workspace and in state-cost space, the best cost
against planner seconds, and a replay tab) and ``<problem>.csv`` (every replayed state).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import aomj
from aomj.export import export
from aomj.viz import PlanRecorder, Recording


def main(argv: list[str] | None = None) -> aomj.PlanResult:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default="kink", help="bundled name or spec path")
    ap.add_argument("--planner", default="ao-rrt")
    ap.add_argument("--time", type=float, default=5.0, help="planning time in seconds")
    ap.add_argument("--iterations", type=int, default=None, help="iteration budget (instead of or with --time)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out-dir", default=".")
    args = ap.parse_args(argv)

    problem = aomj.load_problem(args.problem)
    out = Path(args.out_dir)
    budget = {"iterations": args.iterations} if args.iterations else {"time_limit": args.time}

    # the recording is written atomically when the block ends (also after Ctrl-C)
    with Recording(out / f"{problem.name}.rrd", name=f"example: {problem.name}") as recording:
        recorder = PlanRecorder(problem, recording)  # an event listener; the planner never draws
        result = aomj.plan(problem, args.planner, seed=args.seed, recorder=recorder,
                           on_improve=lambda t, it, c: print(f"  {t:6.2f} s  iteration {it:6d}: cost {c:.4f}"),
                           **budget)
        recorder.finish(result)  # the final best path, the summary and the replay animation

    print(f"{problem.name}: solved={result.solved} cost={result.cost:.4f} after {result.iterations} iterations")
    if not result.solved:
        return result

    # the planner's answer, checked by re-simulating it with mujoco.mj_step from the start
    check = aomj.replay(problem, result.trajectory)
    assert check.reached_goal and check.obstacle_contacts == 0
    assert abs(check.cost - result.cost) <= 1e-9 * max(1.0, result.cost)

    result.trajectory.save(out / f"{problem.name}.json")
    table = export(problem, result.trajectory, out / f"{problem.name}.csv")
    print(f"wrote {problem.name}.json, {problem.name}.rrd and {problem.name}.csv "
          f"({len(table.time)} states: {', '.join(table.names)})")
    return result


if __name__ == "__main__":
    main()
