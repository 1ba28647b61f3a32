"""Drop rounds (aomj.planners.rephase, the AO-x ``refine_drop`` setting): from a pendulum path
that coasts and swings once too often, drop rounds alone reach the optimum's class (one swing
fewer, no coasting) at a cost a retime never reaches; the path replays through plain MuJoCo to
the goal at the refiner's cost; continuous control sets ignore the setting; a seed keeps its
tree with it on."""

from __future__ import annotations

import numpy as np
import pytest

import aomj
from aomj.errors import SettingsError
from aomj.planners.anytime import trajectory_from_rows
from aomj.planners.refine import Refiner
from aomj.planners.rephase import DROP, phases

from test_refine import digest, path_context, problem, rounds, total


def reversals(u: np.ndarray, k: np.ndarray) -> int:
    """How often the pendulum's swing changes direction along segments (u, k), by MuJoCo's own
    semi-implicit Euler of models/pendulum.xml (omega += dt (tau - 9.8 sin theta), then theta
    += dt omega; tests/test_models.py checks the model against it)."""
    th = om = 0.0
    last, count = 0.0, 0
    for tau, n in zip(u[:, 0], k):
        for _ in range(int(n)):
            om += 0.01 * (tau - 9.8 * np.sin(th))
            th += 0.01 * om
            if om != 0.0:
                if last and np.sign(om) != last:
                    count += 1
                last = float(np.sign(om))
    return count


def test_phases_are_runs_of_one_control():
    u = np.array([[2.0], [2.0], [0.0], [-2.0], [-2.0], [2.0]])
    k = np.array([3, 4, 5, 6, 7, 8])
    pu, pn = phases(u, k)
    assert pu[:, 0].tolist() == [2.0, 0.0, -2.0, 2.0] and pn.tolist() == [7, 5, 13, 8]


@pytest.fixture(scope="module")
def extra_pump():
    """An AO-RRT pendulum path (refinement off) with four coasting phases and five swing
    reversals, one more than the optimum's four."""
    p = problem("pendulum")
    first = aomj.plan(p, "ao-rrt", iterations=2500, seed=6, nthread=1, settings={"refine": False})
    traj = first.trajectory
    assert first.cost == pytest.approx(6.58, abs=1e-9)
    assert reversals(traj.controls, traj.steps) == 5
    assert (phases(traj.controls, traj.steps)[0][:, 0] == 0.0).sum() == 4
    return first


def test_drop_rounds_swing_once_fewer_and_stop_coasting(extra_pump):
    """Drop rounds alone take the coasts out and then the extra swing: the path ends in the
    optimum's class (four reversals, no phase at zero torque) within 1 % of the optimum (5.43 s,
    scripts/pendulum_optimum.py), and replays through plain MuJoCo to the goal at its cost."""
    p = problem("pendulum")
    ctx, path = path_context(p, extra_pump.trajectory, seed=0)
    t = ctx.tree
    refiner = Refiner(ctx, variants=32, noise=0.1, repair=1.0, drop=1.0)
    wins, path, best = rounds(p, t, refiner, path, total(p, t, int(path[-1])), 8)
    assert wins >= 3 and refiner.won[DROP] == wins and refiner.drawn[DROP] == 8
    assert refiner.drawn["repair"] == 0 and sum(refiner.drawn[k] for k in refiner.kinds) == 0
    u, k = t.control[path[1:]], t.steps[path[1:]]
    assert reversals(u, k) == 4 and not (phases(u, k)[0][:, 0] == 0.0).any()
    assert best <= 5.43 * 1.01
    assert {tuple(c) for c in u} <= {(-2.0,), (0.0,), (2.0,)}
    assert (k[:-1] >= max(1, p.controls.min_steps)).all() and (k <= p.controls.max_steps).all()
    check = aomj.replay(p, trajectory_from_rows(p, "ao-rrt", t, path, best, 0))
    assert check.reached_goal and check.out_of_bounds == 0 and abs(check.cost - best) <= 1e-9


def test_retime_rounds_alone_keep_the_extra_swing(extra_pump):
    """The same rounds without drops (every one a retime) keep every phase: still five
    reversals, and far from the drop rounds' cost."""
    p = problem("pendulum")
    ctx, path = path_context(p, extra_pump.trajectory, seed=0)
    t = ctx.tree
    refiner = Refiner(ctx, variants=32, noise=0.1, repair=1.0)
    assert DROP not in refiner.drawn
    wins, path, best = rounds(p, t, refiner, path, total(p, t, int(path[-1])), 8)
    assert wins >= 1 and best > 6.0
    assert reversals(t.control[path[1:]], t.steps[path[1:]]) == 5


def test_continuous_controls_ignore_refine_drop():
    """Only a finite control set has phases to drop: on the double integrator the setting
    changes nothing, the tree included."""
    ctx, _ = path_context(problem("double_integrator"), aomj.plan(
        problem("double_integrator"), "ao-rrt", iterations=1500, seed=1, nthread=1,
        settings={"refine": False}).trajectory, seed=0)
    assert Refiner(ctx, variants=32, noise=0.1, repair=1.0, drop=1.0).drop == 0.0
    on = {"refine": True, "refine_repair": 1.0}
    _, plain = digest("double_integrator", "ao-rrt", 600, 0, **on)
    _, dropped = digest("double_integrator", "ao-rrt", 600, 0, refine_drop=1.0, **on)
    assert plain == dropped


def test_drop_rounds_under_the_planner_same_seed_same_tree():
    """With the pendulum's file (half its rounds drop), a seed grows the same tree twice, its
    rounds include drops, and the path replays to the goal at the planner's cost."""
    a, da = digest("pendulum", "ao-rrt", 1500, 3)
    b, db = digest("pendulum", "ao-rrt", 1500, 3)
    assert da == db and a.cost == b.cost
    _, without = digest("pendulum", "ao-rrt", 1500, 3, refine_drop=0.0)
    assert without != da
    check = aomj.replay(problem("pendulum"), a.trajectory)
    assert check.reached_goal and check.out_of_bounds == 0 and abs(check.cost - a.cost) <= 1e-9


@pytest.mark.parametrize("value", [-0.1, 1.5])
def test_bad_refine_drop_is_one_clear_error(value):
    with pytest.raises(SettingsError, match="refine_drop"):
        aomj.plan(problem("pendulum"), "ao-rrt", iterations=10, seed=0, settings={"refine_drop": value})
