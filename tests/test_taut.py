"""Taut rounds of path refinement (aomj.planners.taut, the ``refine_taut`` setting): from a
deliberately bent kink path one round rebuilds it shorter, and the rebuilt path replays through
plain MuJoCo to the goal without touching an obstacle at the cost the refiner said; a few
rounds pull it within 1 % of the optimum; under the planner a seed keeps its tree; a problem without
steering is untouched; a bad share is one clear error."""

from __future__ import annotations

import numpy as np
import pytest

import aomj
from aomj.errors import SettingsError
from aomj.planners.anytime import trajectory_from_rows
from aomj.planners.base import SearchContext
from aomj.planners.refine import Refiner
from aomj.planners.taut import TAUT, TAUT_PASSES
from aomj.propagate import Propagator
from aomj.tree import Tree

from test_refine import digest, problem, refiners_made, total

#: a zigzag through kink's corridor: every corner cut wide and every straight bent
BENT = [(0.15, 0.30), (0.25, 0.22), (0.30, 0.20), (0.40, 0.195), (0.50, 0.205), (0.50, 0.30), (0.60, 0.295),
        (0.70, 0.30), (0.78, 0.28), (0.86, 0.26)]
#: kink's shortest path to the goal ball with the robot's radius (scripts/bench_ao.py's visibility graph)
KINK_OPTIMUM = 0.8529


def bent_kink(seed: int) -> tuple[SearchContext, np.ndarray]:
    """A search context whose tree holds the zigzag alone, as steered legs of whole steps."""
    p = problem("kink")
    st = p.steering
    assert st is not None
    prop = Propagator(p, 1)
    tree = Tree(p.start_state, p.start_x, p.start_sites(), p.model.nu)
    row = 0
    for w in BENT:
        to = tree.x[row].copy()
        to[st.columns] = w
        u, k = st.steer(tree.x[[row]], to[None], p.dt, p.controls.max_steps)
        ext = prop.propagate(tree.state[[row]], tree.cost[[row]], u, k)
        assert ext.feasible[0]
        row = int(tree.add(np.array([row]), ext.state, ext.x, ext.cost, u, ext.steps, ext.sites)[0])
    assert p.goal.contains(tree.x[[row]])[0]
    ctx = SearchContext(problem=p, propagator=prop, tree=tree, rng=np.random.default_rng(seed))
    return ctx, tree.path_to(row)


def taut_rounds(seed: int, n: int) -> tuple[list[float], SearchContext, np.ndarray, Refiner]:
    """``n`` taut rounds from the zigzag: the best cost after each (the zigzag's first)."""
    p = problem("kink")
    ctx, path = bent_kink(seed)
    t = ctx.tree
    refiner = Refiner(ctx, variants=32, noise=0.1, taut=1.0)
    costs = [total(p, t, int(path[-1]))]
    for _ in range(n):
        rows = refiner.round(path, costs[-1] - 0.99 * (p.cost_quantum or 0.0))
        if len(rows):
            assert t.parent[rows[0]] in path  # below a state of the old path
            path = t.path_to(int(rows[-1]))
            costs.append(total(p, t, int(rows[-1])))
        else:
            costs.append(costs[-1])
    return costs, ctx, path, refiner


def test_one_taut_round_rebuilds_a_bent_path_shorter_and_it_replays():
    p = problem("kink")
    costs, ctx, path, refiner = taut_rounds(seed=0, n=1)
    assert refiner.drawn[TAUT] == 1 and refiner.won[TAUT] == 1
    # the zigzag wastes about ten quanta in many small bends; one round saves several at once
    assert costs[1] <= costs[0] - 3 * (p.cost_quantum or 0.0)
    t = ctx.tree
    traj = trajectory_from_rows(p, "ao-rrt", t, path, costs[1], 0)
    check = aomj.replay(p, traj)
    assert check.reached_goal and check.obstacle_contacts == 0 and check.out_of_bounds == 0
    assert abs(check.cost - costs[1]) <= 1e-9
    steps = t.steps[path[1:]]
    cs = p.controls
    assert (steps[:-1] >= cs.min_steps).all() and (steps <= cs.max_steps).all()
    # each leg is a steered straight line at the steering's speed
    norms = np.linalg.norm(t.control[path[1:]], axis=1)
    assert np.allclose(norms, p.steering.speed)


@pytest.mark.parametrize("seed", [0, 2])
def test_a_few_taut_rounds_pull_the_zigzag_within_one_percent_of_the_optimum(seed):
    """Six rounds reach issue 29's bar on kink (0.86: 0.8 % above the optimum, whole quanta),
    which takes hugging the corridor's vertices (legs that stop where a collision was)."""
    costs, *_ = taut_rounds(seed=seed, n=6)
    assert all(a >= b for a, b in zip(costs, costs[1:]))
    assert costs[-1] <= 1.01 * KINK_OPTIMUM < 1.1 * KINK_OPTIMUM < costs[0]


def test_taut_under_the_planner_same_seed_same_tree_and_replayed(monkeypatch):
    """Kink's file turns taut rounds on for both planners: a seed grows one tree, the rounds
    run and win, and the result replays."""
    seen = refiners_made(monkeypatch)
    a, da = digest("kink", "ao-rrt", 1500, 0)
    (r,) = seen
    assert r.taut == 0.5 and r.drawn[TAUT] > 0 and r.won[TAUT] > 0
    b, db = digest("kink", "ao-rrt", 1500, 0)
    assert da == db and a.cost == b.cost
    check = aomj.replay(problem("kink"), a.trajectory)
    assert check.reached_goal and check.obstacle_contacts == 0 and abs(check.cost - a.cost) <= 1e-9
    _, untaut = digest("kink", "ao-rrt", 1500, 0, refine_taut=0.0)
    assert untaut != da


def test_taut_without_steering_changes_nothing(monkeypatch):
    """The pendulum has no steering function: its refiner never draws a taut round, and the
    tree is the one without the setting."""
    seen = refiners_made(monkeypatch)
    _, on = digest("pendulum", "ao-rrt", 1500, 0, refine_taut=1.0)
    assert seen[0].taut == 0.0 and TAUT not in seen[0].drawn
    _, off = digest("pendulum", "ao-rrt", 1500, 0, refine_taut=0.0)
    assert on == off


def test_taut_rounds_keep_to_the_share(monkeypatch):
    """The rounds' charged rollouts stay within refine_share of the run's extensions, one taut
    round's worth over at most (its passes, each at most 4 depths a path state and 8 more)."""
    seen = refiners_made(monkeypatch)
    res, _ = digest("kink", "ao-rrt", 1500, 0, refine_share=0.1, refine_floor=0.1, refine_taut=1.0)
    (r,) = seen
    assert r.drawn[TAUT] > 0
    one_round = TAUT_PASSES * (4 * (int(res.trajectory.steps.size) + 1) + 8) * r.variants
    assert r.extensions <= 0.1 * res.extensions + one_round


@pytest.mark.parametrize("value", [1.5, -0.1])
def test_a_bad_taut_share_is_one_clear_error(value):
    with pytest.raises(SettingsError, match="refine_taut"):
        aomj.plan(problem("kink"), "ao-rrt", iterations=1, seed=0, settings={"refine_taut": value})
