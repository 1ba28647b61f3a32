"""Baselines (M-x, M-x-Prune, RRT*, Anytime-RRT, SST, SST*): every registered planner solves a
small problem and its trajectory replays with the planner's cost; RRT* refuses problems without
steering; settings are typed, listed and strict; runs are seeded; Ctrl-C keeps the best so far.
"""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

import aomj
from aomj.cli import main as cli_main
from aomj.errors import PlannerError, SettingsError
from aomj.events import ExtensionsAdded, NewBest
from aomj.trajectory import replay

BASELINES = ["m-rrt", "m-rrt-prune", "m-est", "m-est-prune", "rrt*", "anytime-rrt", "sst", "sst*"]


@pytest.fixture(scope="module")
def problems():
    return {n: aomj.load_problem(n) for n in ("box", "double_integrator", "pendulum")}


def _case(name: str) -> tuple[str, int]:
    """(problem, iterations) within which seed 0 solves, and seeds 1-5 too except for plain SST
    (on the double integrator, seeds 0-5: RRT-based planners at their default batch of 64 first
    solve after 158-684 iterations, EST-based ones after 104-524; SST solves seeds 0, 2, 3 in
    2000, SST* all six)."""
    if name == "rrt*":
        return "box", 300
    return "double_integrator", 2000 if name.startswith("sst") else 3000


def test_all_baselines_registered():
    names = {p.name for p in aomj.planners()}
    assert set(BASELINES) <= names
    for p in aomj.planners():
        assert p.description and "\n" not in p.description


@pytest.mark.parametrize("name", [p.name for p in aomj.planners()])
def test_solves_and_replays(problems, name):
    prob_name, iters = _case(name)
    prob = problems[prob_name]
    r = aomj.plan(prob, name, iterations=iters, seed=0, nthread=1)
    assert r.solved, f"{name} did not solve {prob_name} in {iters} iterations"
    assert r.planner == name and r.iterations >= iters and r.stop_reason == "iterations"
    assert r.history and r.cost == r.history[-1][2]
    costs = [c for _, _, c in r.history]
    assert all(a >= b for a, b in zip(costs, costs[1:]))
    rep = replay(prob, r.trajectory).report()
    assert rep["reached_goal"] and rep["obstacle_contacts"] == 0 and rep["out_of_bounds"] == 0
    assert abs(rep["cost"] - r.cost) <= 1e-6 * abs(r.cost), (rep, r.cost)
    assert json.loads(json.dumps(r.to_json()))["planner"] == name


def test_rrt_star_needs_steering(problems):
    with pytest.raises(PlannerError, match="pendulum") as e:
        aomj.plan(problems["pendulum"], "rrt*", iterations=10, seed=0)
    msg = str(e.value)
    assert "steering" in msg and "kink" in msg and "box" in msg and "bugtrap" in msg


def test_rrt_star_rewires_and_costs_stay_consistent(problems):
    """After many rewirings every node's cost is its parent's plus its own edge's cost."""
    from aomj.planners.baselines import RRTStar
    from aomj.planners.ao import Budget
    from aomj.settings import make_settings

    info = aomj.get_planner("rrt*")
    pl = RRTStar(problems["box"], "rrt*", make_settings(info.settings), np.random.default_rng(1), 1)
    r = pl.run(Budget(iterations=250))
    assert r.solved and pl.rewires > 0
    t = pl.ctx.tree
    prop = aomj.Propagator(problems["box"], 1)
    rows = np.arange(1, t.n)
    ext = prop.propagate(t.state[t.parent[rows]], t.cost[t.parent[rows]], t.control[rows], t.steps[rows])
    prop.close()
    assert ext.feasible.all()
    np.testing.assert_allclose(ext.cost, t.cost[rows], rtol=0, atol=1e-6)
    np.testing.assert_allclose(ext.x, t.x[rows], rtol=0, atol=1e-6)
    # tree structure: parents precede nothing cyclic; children lists match the parent array
    for row in range(1, t.n):
        assert row in pl.children[int(t.parent[row])]


def test_settings_listed_with_defaults():
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert cli_main(["planners", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(out.getvalue())}
    assert set(BASELINES) <= set(rows)
    s = {x["name"]: x for x in rows["anytime-rrt"]["settings"]}
    assert s["epsilon_f"]["default"] == 0.01 and s["delta_c"]["default"] == 0.1 and s["epsilon_f"]["help"]
    s = {x["name"]: x for x in rows["m-rrt"]["settings"]}
    assert s["restart"]["default"] is True and s["bounded"]["default"] is False and s["cost_weight"]["default"] == 0.0
    s = {x["name"]: x for x in rows["m-est-prune"]["settings"]}
    assert s["restart"]["default"] is True and s["bounded"]["default"] is True and s["prune"]["default"] is True
    s = {x["name"]: x for x in rows["sst*"]["settings"]}
    assert {"selection_radius", "witness_radius", "xi", "initial_iterations"} <= set(s)
    for name in BASELINES:
        assert all(x["help"] for x in rows[name]["settings"]), name


@pytest.mark.parametrize("name", ["rrt*", "anytime-rrt", "sst", "sst*", "m-rrt"])
def test_unknown_or_bad_setting(problems, name):
    with pytest.raises(SettingsError, match="bogus"):
        aomj.plan(problems["box"], name, iterations=5, settings={"bogus": 1})
    with pytest.raises(SettingsError):
        aomj.plan(problems["box"], name, iterations=5, settings={"goal_bias": 2.0})


@pytest.mark.parametrize("name", ["rrt*", "anytime-rrt", "sst", "sst*", "m-rrt-prune"])
def test_same_seed_same_result(problems, name):
    prob = problems["box"] if name == "rrt*" else problems["double_integrator"]
    a = aomj.plan(prob, name, iterations=150, seed=7, nthread=1)
    b = aomj.plan(prob, name, iterations=150, seed=7, nthread=1)
    assert a.cost == b.cost and a.nodes == b.nodes and a.extensions == b.extensions
    assert [(i, c) for _, i, c in a.history] == [(i, c) for _, i, c in b.history]


def test_sst_radii_from_spec_and_sparsity(problems):
    from aomj.planners.baselines import SST
    from aomj.planners.ao import Budget
    from aomj.settings import make_settings

    prob = problems["double_integrator"]
    info = aomj.get_planner("sst")
    pl = SST(prob, "sst", make_settings(info.settings), np.random.default_rng(0), 1)
    pl.run(Budget(iterations=4))
    assert (pl.delta_bn, pl.delta_s) == (0.3, 0.3)  # the reference implementation's radii, from the spec
    pl = SST(prob, "sst", make_settings(info.settings, {"witness_radius": 0.2}), np.random.default_rng(0), 1)
    r = pl.run(Budget(iterations=400))
    assert r.pruned > 0
    t = pl.ctx.tree
    # at most one active node per witness, and witnesses are delta_s apart
    act = np.flatnonzero(pl.active[: t.n])
    reps = pl.wit_rep[pl.wit_rep >= 0]
    assert set(act.tolist()) == set(reps.tolist())
    d = prob.space.distance(pl.wit_x[:, None], pl.wit_x[None])
    assert (d[~np.eye(len(d), dtype=bool)] > pl.delta_s).all()
    # every live node's parent is live; inactive live nodes have children
    alive = np.flatnonzero(pl.alive[: t.n])
    assert pl.alive[t.parent[alive[1:]]].all()
    inactive_live = alive[~pl.active[alive]]
    assert (pl.nchild[inactive_live] > 0).all()
    assert pl.node_count() == len(alive) < t.n

    spec_prob = aomj.load_problem("double_integrator")
    spec_prob.spec = dict(spec_prob.spec, sst={"selection_radius": 0.3, "witness_radius": 0.2})
    pl = SST(spec_prob, "sst", make_settings(info.settings, {"witness_radius": 0.25}), np.random.default_rng(0), 1)
    pl.run(Budget(iterations=4))
    assert (pl.delta_bn, pl.delta_s) == (0.3, 0.25)


@pytest.mark.parametrize("name", ["rrt*", "sst", "anytime-rrt"])
def test_events_and_interrupt_keeps_best(problems, name):
    prob_name, iters = _case(name)
    seen: list[type] = []

    def listener(ev):
        seen.append(type(ev))
        if isinstance(ev, NewBest):
            raise KeyboardInterrupt

    r = aomj.plan(problems[prob_name], name, iterations=iters, seed=0, listeners=[listener], nthread=1)
    assert r.stop_reason == "interrupted" and r.solved
    assert ExtensionsAdded in seen and NewBest in seen
    rep = replay(problems[prob_name], r.trajectory).report()
    assert rep["reached_goal"] and abs(rep["cost"] - r.cost) <= 1e-6 * r.cost
